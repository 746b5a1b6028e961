"""A session captured on the simulated rig carries the truth of what was rendered."""

import datetime as dt
import json

import pytest

from dome_host.catalog import Catalog
from dome_host.session.job import CaptureJob, CaptureRequest
from dome_sim.rigs import provide

pytestmark = pytest.mark.slow


def test_ground_truth_is_written_beside_a_simulated_session(tmp_path):
    store = tmp_path / "store"
    Catalog(store).add_calibration("cal-test", dt.datetime.now(dt.timezone.utc).isoformat(), 24.0,
                                   "calibration/test")
    options = {"n_leds": 3, "n_cameras": 2, "size_px": 16, "noise": False, "workdir": str(tmp_path / "rig")}
    with provide(options) as handle:
        result = CaptureJob(store, CaptureRequest(subject="S0003", frame_period_us=50_000)).run(handle)
    assert result["ok"]
    [session] = list(store.glob("sub-S0003/ses-*"))
    truth = json.loads((session / "truth" / "ground_truth.json").read_text())
    assert truth["subject"]["kind"] == "sphere"
    assert truth["subject"]["rho_s"] == handle.scene.rho_s
    assert len(truth["rig"]["leds"]) == 3 and len(truth["rig"]["cameras"]) == 2
