"""The software trigger's confirmation rule, frame by frame against the controller's report.

Each case builds the frame and the ``frame_report`` a rig would give, with
numbers worked out by hand, and checks the verdict: the rule must accept a
frame exposed inside the LED window and refuse each way of falling outside it.
The adapter's firing and pairing run end to end in tests/test_lab_rig_qemu.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from dome_host.devices.camera import Frame
from dome_host.devices.software_trigger import SoftwareTriggeredCamera

PLANNED = (4_000, 24_000)
BUDGET_US = 30_000
RISE = 5_000_000


class Sensor:
    """Just enough camera for the rule: it is never streamed here."""

    name = "cam0"

    def software_trigger(self, exposure_us=None):
        pass


def adapter() -> SoftwareTriggeredCamera:
    cam = SoftwareTriggeredCamera(Sensor(), link=None, trigger_line=0, latency_budget_us=BUDGET_US)
    cam._planned = PLANNED
    return cam


def report(step: int) -> dict:
    # The controller keeps the LED lit for exposure + budget after the rise.
    return {"step": step, "start_tick": RISE, "end_tick": RISE + PLANNED[step] + BUDGET_US}


def frame(step: int, fired_after_us: int, reaction_us: int, exposure_us: int | None = None,
          fired_step: int | None = None) -> Frame:
    fire_host_s = 100.0 + fired_after_us / 1e6
    camera_clock_offset_us = 7_000_000          # the camera's clock against the host's
    return Frame(camera="cam0", frame_id=step, device_tick=int(fire_host_s * 1e6) + camera_clock_offset_us
                 + reaction_us, exposure_us=PLANNED[step] if exposure_us is None else exposure_us,
                 data=np.zeros((2, 2, 1), np.uint16),
                 meta={"software_trigger": {"step": step if fired_step is None else fired_step, "rise_tick": RISE,
                                            "report_host_time": 100.0, "fire_host_time": fire_host_s,
                                            "fire_tick": RISE + fired_after_us}})


def test_a_frame_inside_the_window_is_accepted():
    cam = adapter()
    assert cam.confirm_against_report(frame(0, 500, 2_000), report(0)) is None
    # 10 ms slower to react than the fastest, fired 500 us after the rise: 10.5 ms of the 30 ms used.
    assert cam.confirm_against_report(frame(1, 500, 12_000), report(1)) is None


def test_a_camera_reacting_past_the_budget_is_refused():
    cam = adapter()
    assert cam.confirm_against_report(frame(0, 500, 2_000), report(0)) is None
    # 29 ms later than its fastest + 1.5 ms host reaction = 30.5 ms > the 30 ms the budget leaves.
    why = cam.confirm_against_report(frame(1, 1_500, 31_000), report(1))
    assert why and "29000 us later than its fastest reaction" in why and "raise trigger_latency_us" in why


def test_a_trigger_fired_too_late_for_a_whole_exposure_is_refused():
    why = adapter().confirm_against_report(frame(0, 30_001, 0), report(0))
    assert why and "30001 us after the LED was lit, past the 30000 us budget" in why


def test_a_frame_of_another_step_or_exposure_is_refused():
    cam = adapter()
    assert "answers the trigger of step 0, not step 1" in cam.confirm_against_report(
        frame(1, 500, 0, fired_step=0), report(1))
    assert "exposure 4000 us is not the planned 24000 us" in cam.confirm_against_report(
        frame(1, 500, 0, exposure_us=4_000), report(1))
    bare = frame(0, 500, 0)
    bare.meta.clear()
    assert cam.confirm_against_report(bare, report(0)) == "no software trigger was fired for it"


def test_a_camera_without_a_software_trigger_cannot_be_software_triggered():
    class Wired:
        name = "cam9"

    with pytest.raises(Exception, match="cam9 has no software trigger"):
        SoftwareTriggeredCamera(Wired(), link=None, trigger_line=3, latency_budget_us=BUDGET_US)
