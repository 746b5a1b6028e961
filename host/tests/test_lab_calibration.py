"""The lab calibration rig's parts that need no device (the rig itself runs in tests/test_lab_rig_qemu.py)."""

from __future__ import annotations

import json

import numpy as np

from dome_host.mcu.plan import PlanStep
from dome_host.protocol.states import NO_LED
from dome_host.session.calibration_frames import frame_period_us
from dome_host.session.lab_calibration import nominal_from_set
from dome_host.session.plan import CapturePlan
from skin_model.io.calibration import LightCalibration


def test_nominal_led_positions_come_from_the_set_in_force(tmp_path):
    assert nominal_from_set(tmp_path) is None
    folder = tmp_path / "calibration" / "20261201T080000Z"
    folder.mkdir(parents=True)
    positions = {0: np.array([0.0, -1000.0, 0.0]), 5: np.array([707.1, -707.1, 0.0])}
    lights = LightCalibration(positions, {c: np.ones(3) for c in positions}, {"cam0": 1.0}, {})
    (folder / "lights.json").write_text(json.dumps(lights.to_json()))
    (folder / "qc.json").write_text("{}")
    got = nominal_from_set(tmp_path)
    assert sorted(got) == [0, 5] and got[5].tolist() == [707.1, -707.1, 0.0]


def test_the_frame_period_fits_the_longest_bracket_and_the_trigger_budget():
    # the daily bracket's longest exposure (80 ms) on a rig with a 65 ms software-trigger budget:
    # settle 2 ms + 80 ms + 65 ms + the firmware's gap, beyond the 83,334 us of 12 fps
    period = frame_period_us((50, 80_000), 65_000)
    assert period > 83_334
    plan = CapturePlan(leds=(NO_LED,), exposures_us=(50, 80_000), trigger_lines={"cam0": 0},
                       frame_period_us=period, trigger_latency_us=65_000)
    plan.validate()
    steps = plan.controller_steps()                  # PlanStep checks the firmware's own limits
    assert all(isinstance(s, PlanStep) and s.is_dark for s in steps)
    # a short exposure keeps the cameras' 12 fps
    assert frame_period_us((1_500, 6_000), 0) == 83_334
