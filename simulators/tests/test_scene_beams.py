"""The analytic scenes are lit by the LEDs' beams, as the calibration rig's LEDs are.

The sphere capture scene's frames (the simulated dome's camera under one LED,
noise-free) are compared with a render written here from the truth file alone:
rays through the lens by OpenCV, ray-sphere intersection, the beam formula of ``leds.json`` in angles, inverse
square, the truth BRDF.  Before the beams reached the analytic scenes these
frames were 1.004-1.022 of such a render, the sphere demo's albedo bias.
"""

import json

import cv2
import numpy as np
import pytest

from dome_sim.brdf_truth import skin_brdf
from dome_sim.camera import SimCamera
from dome_sim.leds import LedModel
from dome_sim.render.radiance import radiance_source
from dome_sim.render.scenes import SphereSubject
from dome_sim.sim_rig import paper_sim_rig

EXPOSURE_S = 0.02


def beam_from_truth(t: dict, emit: np.ndarray) -> np.ndarray:
    """The beam of one LED of ``leds.json`` towards unit emission directions (N, 3), in angles."""
    aim, u, v = (np.asarray(t[k]) for k in ("aim", "u", "v"))
    cos_t = emit @ aim
    theta = np.arccos(np.clip(cos_t, -1.0, 1.0))
    phi = np.arctan2(emit @ v, emit @ u)
    a_u, a_v = t["asymmetry"]
    lobe = np.maximum(cos_t, 0.0) ** t["exponent"] * (1 + a_u * np.sin(theta) * np.cos(phi)
                                                       + a_v * np.sin(theta) * np.sin(phi))
    return np.where(cos_t > 0, np.maximum(lobe, 0.0), 0.0)


def independent_counts(cam, sphere: SphereSubject, t: dict, beam: bool) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free counts above black (H, W, 3) of ``cam`` on the sphere, and the hit mask."""
    K, R = cam.intrinsics(), cam.rotation()
    o = np.asarray(cam.position_mm, float)
    v, u = np.mgrid[0:cam.height, 0:cam.width].astype(float)
    # through the camera's lens by OpenCV's own inverse of its Brown-Conrady terms, not the simulator's
    xy = cv2.undistortPoints(np.stack([u, v], -1).reshape(-1, 1, 2), K, np.asarray(cam.dist, float),
                             criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12))
    xy = xy.reshape(u.shape + (2,))
    d = np.concatenate([xy, np.ones(u.shape + (1,))], -1) @ R
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    b = d @ o                                                  # |o + s d|^2 = r^2
    disc = b * b - (o @ o - sphere.radius_mm ** 2)
    hit = disc > 0
    p = o + (-b - np.sqrt(np.where(hit, disc, 0.0)))[..., None] * d
    p, n = p[hit], p[hit] / sphere.radius_mm
    to = np.asarray(t["position_mm"]) - p
    dist = np.linalg.norm(to, axis=1)
    wi = to / dist[:, None]
    profile = beam_from_truth(t, -wi) if beam else 1.0
    E = (profile * np.clip(np.sum(n * wi, 1), 0, None) / dist ** 2)[:, None] * np.asarray(t["intensity_on_axis"])
    out = np.zeros(hit.shape + (3,))
    out[hit] = skin_brdf(n, wi, -d[hit], np.asarray(sphere.albedo), sphere.rho_s, sphere.m, sphere.eta) * E
    return out * cam.gain * EXPOSURE_S, hit


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    rig = paper_sim_rig(size_px=96, n_leds=12)
    truth = tmp_path_factory.mktemp("beams") / "leds.json"
    LedModel.from_rig(rig, rig.seed).save_truth(truth)
    return rig, json.loads(truth.read_text())["leds"]


def test_sphere_frames_match_an_independent_render_with_the_true_beam(setup):
    rig, truth = setup
    sphere = SphereSubject()
    cache = radiance_source(sphere, rig)
    for cam in rig.cameras[:3]:
        sim = SimCamera(cam, cache, np.random.default_rng(0), noise=False)
        for channel in (0, 5, 11):
            frame = sim.expose(((channel, EXPOSURE_S),), EXPOSURE_S).astype(float) - cam.black_level
            want, hit = independent_counts(cam, sphere, truth[channel], beam=True)
            ok = hit & (want.max(-1) > 200.0) & (want.max(-1) < cam.saturation - cam.black_level - 1)
            assert ok.sum() > 50
            # the frame is the render rounded to whole counts: 0.5 count in >= 200, 0.25 %
            np.testing.assert_allclose(frame[ok], want[ok], rtol=0, atol=0.5 + 1e-9)


def test_an_isotropic_render_is_what_the_sphere_no_longer_matches(setup):
    """Positive control: without the beam the same pixels are off by more than the rounding
    (the beam's fall-off across the sphere, a few per cent)."""
    rig, truth = setup
    cam = rig.cameras[0]
    sim = SimCamera(cam, radiance_source(SphereSubject(), rig), np.random.default_rng(0), noise=False)
    frame = sim.expose(((5, EXPOSURE_S),), EXPOSURE_S).astype(float) - cam.black_level
    iso, hit = independent_counts(cam, SphereSubject(), truth[5], beam=False)
    ok = hit & (iso.max(-1) > 200.0) & (iso.max(-1) < cam.saturation - cam.black_level - 1)
    ratio = iso[ok] / np.maximum(frame[ok], 1.0)
    assert np.ptp(ratio) > 0.01
