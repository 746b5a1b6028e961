"""Host-side plan checks mirror the firmware limits (firmware/core/sequencer.c)."""

from __future__ import annotations

import pytest

from dome_host.mcu import NO_LED, PlanError, PlanStep, schedule, validate_plan
from dome_host.protocol.dictionary import CONSTANTS


def step(**kw):
    base = dict(led=1, level=255, settle_us=2000, exposure_us=10_000, period_us=40_000, trigger_mask=3)
    return PlanStep(**{**base, **kw})


def test_good_and_dark_steps():
    assert step().lit_us == 12_000
    d = PlanStep.dark(1000, 10_000, 40_000, 3)
    assert d.is_dark and d.led == NO_LED


@pytest.mark.parametrize("kw, words", [
    (dict(led=150), "does not exist"),
    (dict(level=0), "level"),
    (dict(led=NO_LED, level=5), "dark"),
    (dict(exposure_us=0), "exposure_us"),
    (dict(settle_us=200_000, exposure_us=50_001, period_us=400_000), "on-time"),
    (dict(settle_us=10_000, exposure_us=30_000, period_us=40_999), "period_us"),
    (dict(settle_us=0, exposure_us=1000, period_us=CONSTANTS["min_period_us"] - 1), "flash-rate"),
    (dict(trigger_mask=1 << 16), "trigger_mask"),
    (dict(led=-1), "non-negative"),
])
def test_bad_steps_refused_with_reason(kw, words):
    with pytest.raises(PlanError, match=words):
        step(**kw)


def test_plan_limits():
    with pytest.raises(PlanError, match="no steps"):
        validate_plan([])
    with pytest.raises(PlanError, match="at most"):
        validate_plan([step()] * (CONSTANTS["max_steps"] + 1))
    with pytest.raises(PlanError, match="caps a sequence"):
        validate_plan([step(period_us=250_000 + 1000, settle_us=0, exposure_us=249_999)] * 240)


def test_schedule():
    s = schedule([step(), step(settle_us=0, period_us=50_000)], 1000)
    assert (s[0].start_tick, s[0].rise_tick, s[0].fall_tick) == (1000, 3000, 13_000)
    assert (s[1].start_tick, s[1].rise_tick, s[1].fall_tick) == (41_000, 41_000, 51_000)
