"""Positive control of the lens model: a distorted session processed with its distortion and without.

A small dome (2 cameras, 16 LEDs, 96 px) whose cameras sit behind a strong
barrel lens captures a sphere through the native firmware and the
trace-driven cameras.  The lights are calibrated from a Fluorilon session
through the lens (``fit_lights`` casts each pixel's ray through
:meth:`PinholeCamera.pixel_rays`).  The sphere session is processed twice by
``process_session``: with cameras.json's ``dist`` (what calibration writes),
and with ``dist`` removed from it, as processing did before it projected
through the lens.  Ignoring the lens must be measurably worse.
"""

import json
from dataclasses import replace

import numpy as np
import pytest

from dome_calibration.lights import fit_lights
from dome_calibration.store import write_calibration
from dome_calibration.targets import PlanarTarget
from dome_host.session.capture import run_capture
from dome_host.session.manifest import session_manifest
from dome_host.session.plan import CapturePlan
from dome_host.store.session_store import new_session, record_scan
from dome_sim.dome import SimulatedDome
from dome_sim.render.scenes import FluorilonTarget, SphereSubject
from dome_sim.rig import demo_rig
from skin_model.geometry.camera import PinholeCamera
from skin_model.geometry.mesh import Mesh, write_obj
from skin_model.hdr import merge_hdr
from skin_model.io.session import Session
from skin_model.pipeline.process import process_session
from skin_model.radiometry import RADIOMETRY_FILE, CameraRadiometry, RadiometrySet

pytestmark = pytest.mark.slow
EXPOSURES_US = (4_000, 24_000)
# k1 -2.0 at this rig's narrow field (frame corner at normalised radius 0.10): 1.4 px at the corners of
# the 96 px frame, 0.7 px at the sphere's silhouette; the same normalised displacement as a 5 px
# corner shift at 1300 px (a stronger lens than dome_sim.lens's 25 mm one, so that one small test
# resolves the difference; the demo's own figures are in docs/simulators.md)
STRONG_BARREL = (-2.0, 0.0, 0.0, 0.0, 0.0)


def _capture(dome, store, subject, calibration):
    infos = {n: c.info for n, c in dome.cameras.items()}
    plan = CapturePlan(leds=tuple(l.channel for l in dome.rig.leds), exposures_us=EXPOSURES_US,
                       trigger_lines=dome.trigger_lines)
    writer = new_session(store, subject, session_manifest(plan, infos, dome.identity, calibration),
                         {n: (i.height, i.width, i.channels) for n, i in infos.items()}, len(plan.meanings()))
    result = run_capture(dome.link, dome.cameras, plan, writer)
    writer.close()
    assert not result.missing
    return writer.path


@pytest.fixture(scope="module")
def distorted_session(tmp_path_factory):
    """The sphere session of the lensed rig and its calibration folder."""
    tmp = tmp_path_factory.mktemp("lens")
    rig = demo_rig(n_leds=16, n_cameras=2, size_px=96, seed=7)
    rig.cameras = [replace(c, dist=STRONG_BARREL) for c in rig.cameras]
    store = tmp / "store"
    with SimulatedDome(rig, FluorilonTarget(), tmp / "rig", noise=False) as dome:
        fluorilon = Session.open(_capture(dome, store, "fluorilon", {"folder": None}))
    hdr = {}                    # the fit runs with the dome shut down: no heartbeats are due
    for spec in rig.cameras:
        for l in fluorilon.leds:
            frames, t_s = fluorilon.exposure_stack(spec.name, l)
            hdr[(spec.name, l)] = merge_hdr(frames, t_s, spec.black_level, spec.saturation)
    cams = {c.name: PinholeCamera.from_json(c.geometry_json()) for c in rig.cameras}
    lights, _ = fit_lights(hdr, cams, {l.channel: np.asarray(l.position_mm) for l in rig.leds},
                           PlanarTarget(), reference_camera=rig.cameras[0].name)
    radiometry = RadiometrySet({c.name: CameraRadiometry.linear(c.black_level, c.saturation, (c.height, c.width))
                                for c in rig.cameras}, {}, rig.cameras[0].name, "declared: ideal sensor")
    folder = write_calibration(store, lights, rig.cameras_json(), {"verdict": "pass"},
                               extra={RADIOMETRY_FILE: radiometry.to_json()})
    with SimulatedDome(rig, SphereSubject(), tmp / "rig2", noise=False) as dome:
        session = _capture(dome, store, "S0001", {"folder": str(folder.resolve()), "uid": folder.name})
    (session / "scan").mkdir()
    write_obj(session / "scan" / "mesh.obj", Mesh(*SphereSubject().scanner_mesh(4)))
    record_scan(session, "scan/mesh.obj")
    return session, folder


def _albedo_errors(session, out):
    process_session(session, out, progress=lambda s: None, refine=False, write_maps=False)
    params = np.load(out / "vertex_params.npz")
    err = np.abs(params["albedo"] / np.asarray(SphereSubject().albedo) - 1.0)
    err = err[np.all(np.isfinite(err), axis=1)].max(axis=1)
    return float(np.median(err)), float(np.percentile(err, 95))


def test_processing_that_ignores_the_lens_is_measurably_worse(distorted_session, tmp_path):
    session, folder = distorted_session
    with_lens = _albedo_errors(session, tmp_path / "with")
    doc = json.loads((folder / "cameras.json").read_text())
    assert all(np.any(np.asarray(c["dist"]) != 0) for c in doc["cameras"])
    for c in doc["cameras"]:
        del c["dist"]                                   # processing as it was: the lens ignored
    (folder / "cameras.json").write_text(json.dumps(doc))
    without = _albedo_errors(session, tmp_path / "without")
    print(f"albedo error median / p95: with the lens {with_lens[0]:.4f} / {with_lens[1]:.4f}, "
          f"lens ignored {without[0]:.4f} / {without[1]:.4f}")
    # measured (noise-free render, so the same on every run): median 1.57 % with the lens, 2.45 %
    # with it ignored; 95th percentile 13.2 % and 14.3 % (the sphere's grazing rim, where both err).
    # Ignoring the lens must cost at least half a point of median albedo error and raise the tail.
    assert without[0] > with_lens[0] + 0.005
    assert without[1] > with_lens[1]
