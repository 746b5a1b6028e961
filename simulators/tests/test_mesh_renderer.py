"""The mesh renderer against closed forms, the truth BRDF, and the cost of its effects."""

import math
import time

import numpy as np
import pytest

from dome_sim.brdf_truth import skin_brdf
from dome_sim.geodesic import paper_rig
from dome_sim.leds import LedModel
from dome_sim.render.mesh_renderer import MeshRenderer
from dome_sim.rig import CameraSpec, LedSpec, Rig
from dome_sim.subjects import MeshSubject, make_face, plane_patch

LED = (300.0, 0.0, 400.0)          # 500 mm from the origin, cos(theta_i) = 0.8 on a +z plane
I0 = (2.0e5, 1.0e5, 5.0e4)


def one_led_rig(cam_pos=(0.0, 0.0, 1000.0), size=33):
    cam = CameraSpec("c", 0, cam_pos, (0.0, 0.0, 0.0), 800.0, size, size, gain=1.0)
    return Rig(leds=[LedSpec(0, LED, I0)], cameras=[cam], seed=1)


def test_flat_lambertian_patch_is_rho_over_pi_I_cos_over_d2():
    rig = one_led_rig()
    img = MeshRenderer(plane_patch(albedo=(0.8, 0.5, 0.2)), rig, LedModel.from_rig(rig), ()).render(0, 0)
    expect = np.array([0.8, 0.5, 0.2]) / math.pi * np.array(I0) * 0.8 / 500.0**2
    np.testing.assert_allclose(img[16, 16], expect, rtol=1e-5)          # float32 image


def test_beam_spread_scales_the_closed_form_by_the_led_falloff():
    rig = one_led_rig()
    leds = LedModel.from_rig(rig)
    img = MeshRenderer(plane_patch(albedo=(0.8, 0.8, 0.8)), rig, leds, ("beam_spread",)).render(0, 0)
    w = -np.array(LED) / 500.0
    expect = 0.8 / math.pi * np.array(I0) * 0.8 / 500.0**2 * leds.falloff(0, w[None])[0]
    np.testing.assert_allclose(img[16, 16], expect, rtol=1e-5)


def test_skin_patch_matches_the_truth_brdf_with_specular():
    rig = one_led_rig(cam_pos=(-300.0, 0.0, 400.0))                    # mirror direction: a highlight
    patch = plane_patch(albedo=(0.5, 0.4, 0.3), rho_s=0.4, m=0.3, diffuse_model="fresnel")
    img = MeshRenderer(patch, rig, LedModel.from_rig(rig), ("specular",)).render(0, 0)
    n, wi, wo = np.array([0, 0, 1.0]), np.array(LED) / 500.0, np.array([-300.0, 0, 400.0]) / 500.0
    f = skin_brdf(n, wi, wo, np.array([0.5, 0.4, 0.3]), 0.4, 0.3)
    np.testing.assert_allclose(img[16, 16], f * np.array(I0) * 0.8 / 500.0**2, rtol=1e-5)


def _occluded_scene():
    ground = plane_patch(300.0, 31, albedo=(0.6, 0.6, 0.6))
    lid = plane_patch(40.0, 5, albedo=(0.6, 0.6, 0.6), centre_mm=(0.0, 0.0, 50.0))
    v = np.concatenate([ground.vertices_mm, lid.vertices_mm])
    f = np.concatenate([ground.faces, lid.faces + len(ground.vertices_mm)])
    mesh = MeshSubject(v, f, np.concatenate([ground.uv, lid.uv]), np.full((len(v), 3), 0.6),
                       np.zeros(len(v)), np.full(len(v), 0.3), diffuse_model="lambert")
    cam = CameraSpec("c", 0, (600.0, 0.0, 800.0), (0.0, 0.0, 0.0), 900.0, 41, 41, gain=1.0)
    rig = Rig(leds=[LedSpec(0, (0.0, 0.0, 800.0), I0)], cameras=[cam], seed=1)
    return mesh, rig


def test_shadow_maps_darken_exactly_what_an_occluder_hides():
    mesh, rig = _occluded_scene()
    leds = LedModel.from_rig(rig)
    lit = MeshRenderer(mesh, rig, leds, ()).render(0, 0)
    r = MeshRenderer(mesh, rig, leds, ("shadows",))
    shadowed = r.render(0, 0)
    assert lit[20, 20].min() > 0 and shadowed[20, 20].max() == 0.0     # the origin is under the lid
    np.testing.assert_allclose(shadowed[20, 2], lit[20, 2], rtol=1e-6)  # far from it: lit in both
    assert r.stats["shadow_maps"] == 1


@pytest.fixture(scope="module")
def face_setup():
    rig = paper_rig(seed=2, size_px=200)
    return make_face(seed=2, texture_px=128, motion=True), rig, LedModel.from_rig(rig)


def test_shadows_cost_measurably_more_than_no_shadows(face_setup):
    face, rig, leds = face_setup
    timings = {}
    for name, effects in (("off", ("specular",)), ("on", ("specular", "shadows"))):
        r = MeshRenderer(face.mesh, rig, leds, effects, shadow_map_px=1024)
        r.render(6, 0)                                                  # G-buffer and JIT warm
        best = math.inf
        for rep in range(2):
            t0 = time.perf_counter()
            for ch in range(1 + 10 * rep, 11 + 10 * rep):               # a new LED: a new shadow map
                r.render(6, ch)
            best = min(best, time.perf_counter() - t0)
        timings[name] = (best, r.stats)
    assert timings["off"][1]["shadow_maps"] == 0 and timings["off"][1]["shadow_lookups"] == 0
    assert timings["on"][1]["shadow_maps"] == 21
    # a 1024^2 shadow map of 40k triangles per LED against shading ~25k pixels: ~5x here; 1.5x
    # leaves room for a noisy 2-core machine
    assert timings["on"][0] > 1.5 * timings["off"][0]


def test_face_renders_finite_and_subsurface_softens_but_keeps_light(face_setup):
    face, rig, leds = face_setup
    base = MeshRenderer(face.mesh, rig, leds, ("shadows",)).render(6, 75)
    sss = MeshRenderer(face.mesh, rig, leds, ("shadows", "subsurface"))
    soft = sss.render(6, 75)
    assert np.all(np.isfinite(soft)) and soft.min() >= 0
    assert 0.05 < np.mean(base.sum(-1) > 0) < 0.9
    assert soft.sum() == pytest.approx(base.sum(), rel=0.1)             # blur moves light, keeps most
    assert sss.stats["blur_passes"] == 6


def test_motion_moves_the_face_only_when_the_effect_is_on(face_setup):
    face, rig, leds = face_setup
    still = MeshRenderer(face.mesh, rig, leds, ())
    moving = MeshRenderer(face.mesh, rig, leds, ("motion",))
    np.testing.assert_array_equal(still.render(3, 10, t_s=7.0), still.render(3, 10, t_s=0.0))
    np.testing.assert_allclose(moving.render(3, 10, t_s=0.0), still.render(3, 10), rtol=1e-6)
    assert np.abs(moving.render(3, 10, t_s=7.0) - still.render(3, 10)).max() > 0
