"""Simulate-calibrate-recover: the daily routine on the simulated dome against its ground truth.

One daily run (module fixture) on a paper-layout dome at demo resolution
(16 cameras, 320 px wide, 10 LEDs), then a lights-only run on the next day
with one LED dimmed 5% overnight.  The simulator renders with effects the
fit does not model (a cos^p beam with a tilted die, colour crosstalk, PRNU,
Bayer mosaic and demosaic, a cubic response, shot and read noise).
"""

import json

import numpy as np
import pytest

from dome_calibration.beam import face_region_points, nominal_aim
from dome_calibration.daily import run_daily
from dome_calibration.radiometry import CameraRadiometry
from dome_calibration.store import calibration_status, latest_calibration
from dome_sim.targets.provider import SimCalibrationRig
from skin_model.io.calibration import LightCalibration

pytestmark = pytest.mark.slow
N_LEDS, SEED, DIMMED = 10, 3, 4


@pytest.fixture(scope="module")
def day0(tmp_path_factory):
    store = tmp_path_factory.mktemp("store")
    rig = SimCalibrationRig(n_leds=N_LEDS, seed=SEED)
    ok, results, folder = run_daily(rig, store, echo=lambda s: None)
    assert ok, [r.line() for r in results]
    return rig, store, folder, results


def light_errors(lights: LightCalibration, truth, crosstalk):
    """Relative errors after one global scale per channel (the reference camera's units).

    ``radiance``: I towards the head centre per LED; ``falloff``: I over the face region
    relative to that LED's own value towards the head centre.  Truth is seen through the
    reference camera's colour crosstalk, which the per-channel fit measures.
    """
    face = face_region_points()
    fit0, tru0, fitF, truF = [], [], [], []
    for l in sorted(lights.intensity):
        fit0.append(lights.intensity[l] * lights.beam[l](nominal_aim(lights.positions_mm[l])[None])[0])
        tru0.append(crosstalk @ truth.intensity(l, nominal_aim(truth.position_mm[l])[None])[0])
        d = face - lights.positions_mm[l]
        dt = face - truth.position_mm[l]
        fitF.append(lights.intensity[l] * lights.beam[l](d / np.linalg.norm(d, axis=1, keepdims=True)))
        truF.append(truth.intensity(l, dt / np.linalg.norm(dt, axis=1, keepdims=True)) @ crosstalk.T)
    r0 = np.array(fit0) / np.array(tru0)
    radiance = r0 / np.median(r0, axis=0) - 1
    falloff = np.array(fitF) / np.array(truF) / r0[:, None, :] - 1
    return np.abs(radiance).max(), np.abs(falloff).max()


def test_led_radiance_and_beam_falloff_within_one_percent_over_the_face(day0):
    rig, store, folder, _ = day0
    lights = LightCalibration.read(folder / "lights.json")
    assert len(lights.intensity) == N_LEDS and len(lights.beam) == N_LEDS
    rad, fall = light_errors(lights, rig.leds, rig.sensors["cam00"].crosstalk)
    # acceptance (issue): 1%.  Measured ~0.2-0.5% and ~0.15%: block-mean shot noise (0.3% per
    # sample over thousands of samples), the 2nd-degree polynomial against cos^p (~0.1% over +-7 deg)
    assert rad < 0.01, rad
    assert fall < 0.01, fall
    pos_err = [np.linalg.norm(lights.positions_mm[l] - rig.leds.position_mm[l]) for l in lights.intensity]
    # mounting errors are 2 mm (sigma per axis); the inverse-square refinement must do better
    assert np.median(pos_err) < 1.5


def test_camera_geometry_response_and_colour_against_truth(day0):
    rig, store, folder, _ = day0
    cams = {c["name"]: c for c in json.loads((folder / "cameras.json").read_text())["cameras"]}
    assert set(cams) == set(rig.specs)
    for name, c in cams.items():
        assert c["reprojection_rms_px"] < 0.2          # acceptance (issue): 0.2 px
        spec = rig.specs[name]
        K = np.asarray(c["K"])
        # narrow field (18 deg): focal length and distance along the axis trade off, the weak
        # direction of the fit; measured up to ~1% and ~6 mm at 1050 mm (the rays, and so the
        # target points the light fit uses, move far less)
        assert K[0, 0] == pytest.approx(spec.focal_px, rel=0.02)
        centre = -np.asarray(c["R"]).T @ np.asarray(c["t_mm"])
        assert np.linalg.norm(centre - np.asarray(spec.position_mm)) < 15.0
    for name in ("cam00", "cam07", "cam15"):
        radio = CameraRadiometry.from_json(cams[name]["radiometry"])
        sensor = rig.sensors[name]
        dn = np.arange(4096)
        use = (dn > sensor.black_level + 0.02 * sensor.full_well_counts) & (dn < radio.usable_max_dn)
        ratio = radio.inverse_lut()[use] / sensor.inverse_response_lut()[use]
        # acceptance (issue): response within 1% over the usable range (up to one scale: units)
        assert np.abs(ratio / np.median(ratio) - 1).max() < 0.01
    m = np.asarray(cams["cam07"]["colour_matrix"]) @ rig.sensors["cam07"].crosstalk
    # M undoes the crosstalk up to the camera's gain: off-diagonals below 1% of the diagonal
    assert np.abs(m / np.diag(m).mean() - np.eye(3)).max() < 0.01


def test_fiber_calibration_is_in_the_set(day0):
    rig, store, folder, _ = day0
    doc = json.loads((folder / "fiber.json").read_text())
    truth = rig.fiber_rig().truth()
    assert doc["dark"]["doubling_c"] == pytest.approx(truth["dark_doubling_c"], rel=0.05)
    assert doc["phantom_check_rms"] < 0.05


def test_an_led_dimmed_five_percent_overnight_is_flagged_as_drift(day0, tmp_path):
    rig, store, folder, _ = day0
    rig1 = SimCalibrationRig(n_leds=N_LEDS, seed=SEED, day=1.0, dimmed={DIMMED: 0.95})
    ok, results, new = run_daily(rig1, store, only={"lights"}, echo=lambda s: None)
    assert ok and new != folder
    drift = results[0].figures["drift"]
    assert [l for l, _ in drift["flagged"]] == [DIMMED]
    assert drift["ratio"][str(DIMMED)] == pytest.approx(0.95, abs=0.01)
    qc = json.loads((new / "qc.json").read_text())
    assert qc["inherited"]["parts"] == ["radiometry", "geometry", "colour", "fiber"]
    assert calibration_status(store).state == "ok"


@pytest.mark.parametrize("fault, step, words", [
    ({"missing_cameras": ["cam05"]}, None, "cam05"),
    ({"target_offset_mm": [4000.0, 0.0, 0.0]}, {"lights"}, "not in view"),
    ({"overexpose": 40.0}, {"lights"}, "saturated"),
])
def test_bad_inputs_stop_the_step_and_keep_the_set_in_force(day0, fault, step, words):
    rig, store, _, _ = day0
    before = latest_calibration(store)
    ok, results, record = run_daily(SimCalibrationRig(n_leds=N_LEDS, seed=SEED, **fault), store, only=step,
                                    echo=lambda s: None)
    assert not ok
    assert words in " ".join(results[-1].reasons) and results[-1].fix
    assert record.name.endswith("-failed")
    assert latest_calibration(store) == before
