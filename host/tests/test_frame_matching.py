"""FrameMatcher: the k-th frame with the k-th trigger, whichever comes first, and its checks.

The matcher is fed plain trigger records and frames, as a hardware-trigger
pass (the controller's frame reports) or a software-trigger pass would feed it.
"""

from __future__ import annotations

import numpy as np

from dome_host.devices.camera import Frame, FrameStatus
from dome_host.session.frame_matching import FrameMatcher
from dome_host.session.plan import StepMeaning

PERIOD_US = 50_000
SHAPE = (2, 3)
MEANINGS = [StepMeaning(index=10 + k, led=k, exposure_index=0, exposure_us=4_000) for k in range(4)]


def _matcher(needed=None) -> FrameMatcher:
    needed = needed if needed is not None else {("cam", m.index) for m in MEANINGS}
    return FrameMatcher(MEANINGS, needed, {"cam": SHAPE}, {"cam": 4095}, PERIOD_US)


def _frame(k: int, exposure_us: int = 4_000, offset: int = 700, **kw) -> Frame:
    return Frame("cam", k, k * PERIOD_US + offset, exposure_us, np.full(SHAPE, 100 + k, np.uint16), **kw)


def _trigger(m: FrameMatcher, k: int, width_us: int = 4_000):
    return m.add_trigger(k, k * PERIOD_US, k * PERIOD_US + width_us)


def test_frames_and_triggers_match_in_either_order():
    m = _matcher()
    assert m.add_frame("cam", _frame(0)) == []                 # no trigger record yet: it waits
    [first] = _trigger(m, 0)
    assert (first.meaning.index, first.problem, first.start_tick) == (10, None, 0)
    assert _trigger(m, 1) == []                                # no frame yet: it waits
    [second] = m.add_frame("cam", _frame(1))
    assert second.meaning.led == 1 and second.problem is None and second.end_tick == PERIOD_US + 4_000


def test_an_exposure_that_is_not_the_trigger_width_is_rejected_with_the_reason():
    m = _matcher()
    _trigger(m, 0, width_us=4_000)
    # 2 % of 4 ms + 2 us = 82 us is the tolerance: 100 us off is a mismatch
    [match] = m.add_frame("cam", _frame(0, exposure_us=4_100))
    assert "does not match the trigger's 4000 us" in match.problem
    _trigger(m, 1)
    [close] = m.add_frame("cam", _frame(1, exposure_us=4_050))
    assert close.problem is None


def test_a_frame_counter_out_of_step_is_caught_by_its_timestamp():
    m = _matcher()
    for k in range(3):
        _trigger(m, k)
        assert m.add_frame("cam", _frame(k))[0].problem is None
    _trigger(m, 3)
    # frame 3 carries the timestamp of a frame one period later: the counter slipped
    [slipped] = m.add_frame("cam", _frame(3, offset=700 + PERIOD_US))
    assert "frame counter out of step" in slipped.problem


def test_bad_pixels_and_camera_status_are_rejected_and_unneeded_or_invented_frames_yield_nothing():
    m = _matcher(needed={("cam", 10), ("cam", 11)})
    _trigger(m, 0)
    [bad] = m.add_frame("cam", _frame(0, status=FrameStatus.INCOMPLETE))
    assert "marked it incomplete" in bad.problem
    _trigger(m, 1)
    over = _frame(1)
    over.data[0, 0] = 5000
    assert "beyond the sensor's maximum" in m.add_frame("cam", over)[0].problem
    _trigger(m, 2)
    assert m.add_frame("cam", _frame(2)) == []                 # step 12 is not needed this pass
    m.add_trigger(7, 7 * PERIOD_US, 7 * PERIOD_US + 4_000)
    assert m.add_frame("cam", _frame(7)) == []                 # beyond the pass: nothing to match
