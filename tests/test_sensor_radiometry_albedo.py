"""A richer sensor, calibrated, gives the albedo of an ideal one (issue 11, radiometry).

The same sphere is captured twice through the native firmware and the
trace-driven cameras: once by ideal linear cameras, once by cameras with the
simulator's sensor model (a cubic response, vignetting with pixel
non-uniformity, colour crosstalk, shot and read noise: ``dome_sim.sensor``).
For the richer sensor the calibration fits its radiometry as the daily routine
does (black level, response and vignetting from dark frames, a flat-field
bracket and flat frames, :func:`dome_calibration.radiometry.calibrate_camera_radiometry`;
a colour matrix from chart patches, :func:`dome_calibration.colour.fit_colour_matrix`;
the lights from a Fluorilon session merged through that radiometry) and
writes ``radiometry.json``; the ideal rig declares a linear one.  Both
sessions are processed by ``process_session`` with their calibration in force.
"""

import json

import numpy as np
import pytest

from dome_calibration.colour import CHART_REFLECTANCE, fit_colour_matrix
from dome_calibration.lights import fit_lights
from dome_calibration.radiometry import calibrate_camera_radiometry
from dome_calibration.store import write_calibration
from dome_calibration.targets import PlanarTarget
from dome_host.session.capture import run_capture
from dome_host.session.manifest import session_manifest
from dome_host.session.plan import CapturePlan
from dome_host.store.session_store import new_session, record_scan
from dome_sim.dome import SimulatedDome
from dome_sim.render.scenes import FluorilonTarget, SphereSubject
from dome_sim.rig import demo_rig
from dome_sim.sensor import SensorModel, flat_field_bracket
from skin_model.geometry.camera import PinholeCamera
from skin_model.geometry.mesh import Mesh, write_obj
from skin_model.hdr import merge_hdr
from skin_model.io.session import Session
from skin_model.pipeline.process import process_session
from skin_model.radiometry import RADIOMETRY_FILE, CameraRadiometry, RadiometrySet

pytestmark = pytest.mark.slow
RICH = {"bayer": False, "demosaic": False, "noise": True, "vignetting": True, "nonlinear": True}
EXPOSURES_US = (4_000, 24_000)
BRACKET_S = 0.05e-3 * 2.0 ** (np.arange(33) / 3)          # the daily plan's: 1/3 stop to 80 ms
WORK_LIGHT = np.array([1.0, 0.95, 0.85])


def _fit_radiometry(rig, rng):
    """Each camera's radiometry and colour matrix, fitted from frames of its own sensor model."""
    radios, mats = {}, {}
    chart_level = 2.0 * 2000.0 / (rig.cameras[0].gain * 0.02)          # one chart, the same light for all
    for spec in rig.cameras:
        sensor = SensorModel.from_camera(spec, seed=rig.seed, **RICH)     # the dome's camera, same seed
        level = 2000.0 / (sensor.gain * 0.02)                            # mid-range at 20 ms
        dark = flat_field_bracket(sensor, (0.0, 0.0, 0.0), np.full(2, 0.2e-3), rng)
        bracket = flat_field_bracket(sensor, (level,) * 3, BRACKET_S, rng)
        flat = flat_field_bracket(sensor, (level,) * 3, np.full(4, 12e-3), rng)
        radio, _ = calibrate_camera_radiometry(dark, bracket, BRACKET_S, flat, 12e-3, sensor.bit_depth)
        rgb = []
        for rho in CHART_REFLECTANCE:                                    # each patch filling the frame
            frames = flat_field_bracket(sensor, tuple(chart_level * rho * WORK_LIGHT), [10e-3, 40e-3], rng)
            rgb.append(np.nanmean(radio.hdr(frames, [10e-3, 40e-3]).reshape(-1, 3), axis=0))
        mats[spec.name], _ = fit_colour_matrix(np.array(rgb), np.ones(len(rgb), bool))
        radios[spec.name] = radio
    return RadiometrySet(radios, mats, rig.cameras[0].name, "fitted in the test")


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


def _day(tmp_path, effects):
    rig = demo_rig(n_leds=16, n_cameras=2, size_px=96, seed=7)
    store = tmp_path / "store"
    rng = np.random.default_rng(11)
    if effects is None:
        radiometry = RadiometrySet({c.name: CameraRadiometry.linear(c.black_level, c.saturation, (c.height, c.width))
                                    for c in rig.cameras}, {}, rig.cameras[0].name, "declared: ideal sensor")
    else:
        radiometry = _fit_radiometry(rig, rng)
    with SimulatedDome(rig, FluorilonTarget(), tmp_path / "rig", sensor_effects=effects) as dome:
        fluorilon = Session.open(_capture(dome, store, "fluorilon", {"folder": None}))
        hdr = {}
        for c in fluorilon.cameras:
            for l in fluorilon.leds:
                frames, t_s = fluorilon.exposure_stack(c, l)
                hdr[(c, l)] = radiometry.cameras[c].hdr(frames, t_s)        # the daily lights step's merge
        cams = {c.name: PinholeCamera.from_json(c.geometry_json()) for c in rig.cameras}
        lights, _ = fit_lights(hdr, cams, {l.channel: np.asarray(l.position_mm) for l in rig.leds},
                               PlanarTarget(), reference_camera=rig.cameras[0].name)
        folder = write_calibration(store, lights, rig.cameras_json(), {"verdict": "pass"},
                                   extra={RADIOMETRY_FILE: radiometry.to_json()})
        dome.set_scene(SphereSubject())
        session = _capture(dome, store, "S0001", {"folder": str(folder.resolve()), "uid": folder.name})
    (session / "scan").mkdir()
    write_obj(session / "scan" / "mesh.obj", Mesh(*SphereSubject().scanner_mesh(4)))
    record_scan(session, "scan/mesh.obj")
    return process_session(session, progress=lambda s: None, refine=False, write_maps=False)


def test_a_calibrated_rich_sensor_gives_the_ideal_sensors_albedo(tmp_path):
    ideal = _day(tmp_path / "ideal", None)
    rich = _day(tmp_path / "rich", RICH)
    a_ideal, a_rich = np.array(ideal["albedo_median"]), np.array(rich["albedo_median"])
    truth = np.array(SphereSubject().albedo)
    # Issue 11: within 1 % of the ideal sensor.  Both see the same sphere under the same LEDs; what
    # differs is the sensor, its fitted radiometry (response residual < 0.1 %, vignetting fit with
    # 0.4 % PRNU left per pixel, colour matrix from 24 noisy patches) and independent shot noise,
    # which the median over ~1000 vertices averages to < 0.1 %.
    np.testing.assert_allclose(a_rich, a_ideal, rtol=0.01)
    assert np.all(np.abs(a_ideal / truth - 1) < 0.05)                  # and both are the sphere's albedo
