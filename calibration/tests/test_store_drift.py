"""Versioned sets, status for capture, and the drift flag."""

import datetime as dt
import json

import numpy as np

from dome_calibration.drift import DRIFT_THRESHOLD, compare_lights
from dome_calibration.store import (calibration_status, latest_calibration, write_calibration,
                                    write_failed_attempt)
from skin_model.io.calibration import LightCalibration


def _lights(scale=None):
    scale = scale or {}
    return LightCalibration({l: np.array([0.0, 0.0, 900.0]) for l in range(6)},
                            {l: np.full(3, 1e6 * (1 + 0.01 * l) * scale.get(l, 1.0)) for l in range(6)},
                            {"cam00": 1.0}, {})


def test_status_is_missing_then_ok_then_stale(tmp_path):
    assert calibration_status(tmp_path).state == "missing"
    folder = write_calibration(tmp_path, _lights(), {"cameras": []}, {"verdict": "pass"})
    st = calibration_status(tmp_path)
    assert st.state == "ok" and st.folder == folder
    later = dt.datetime.now(dt.timezone.utc) + dt.timedelta(hours=25)
    st = calibration_status(tmp_path, now=later)
    assert st.state == "stale" and "validity" in st.reasons[0]


def test_a_failed_run_keeps_the_set_in_force_and_is_reported(tmp_path):
    folder = write_calibration(tmp_path, _lights(), {"cameras": []}, {"verdict": "pass"})
    before = (folder / "lights.json").read_text()
    failed = write_failed_attempt(tmp_path, {"failed_step": "lights"})
    assert latest_calibration(tmp_path) == folder
    assert (folder / "lights.json").read_text() == before
    assert not (failed / "lights.json").exists()
    assert json.loads((failed / "qc.json").read_text())["verdict"] == "fail"
    assert any("failed" in r for r in calibration_status(tmp_path).reasons)


def test_an_led_dimmed_five_percent_is_flagged_and_common_changes_are_not():
    old = _lights()
    # every LED 1% brighter (a camera gain change), LED 3 also 5% dimmer, LED 1 0.3% (normal wander)
    new = _lights({l: 1.01 * (0.95 if l == 3 else 1.003 if l == 1 else 1.0) for l in range(6)})
    report = compare_lights(new, old)
    assert [l for l, _ in report.flagged] == [3]
    assert abs(report.global_change - 0.01) < 1e-3
    assert 0.05 - DRIFT_THRESHOLD > 0.02          # the 5% drop clears the threshold by a wide margin
