"""Sequencer plans: one step per camera trigger slot, checked on the host
against the same limits the firmware enforces (firmware/core/sequencer.c),
so a bad plan is refused with a plain message before it is uploaded.

Step k starts at t0 = start_tick + sum of earlier period_us: LED on at t0,
trigger lines rise at t0 + settle_us and fall at t0 + settle_us +
exposure_us (the LED goes off with them), the next step starts at
t0 + period_us.  Interleaved or two-pass HDR orders are only a matter of
step order and exposure_us (see docs/firmware.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

from dome_host.errors import DomeError
from dome_host.protocol.dictionary import CONSTANTS

NO_LED = CONSTANTS["no_led"]


class PlanError(DomeError, ValueError):
    """A plan step or plan outside the firmware limits."""


@dataclass(frozen=True)
class PlanLimits:
    """The firmware limits a plan is held to (identify reports the live ones)."""

    max_steps: int = CONSTANTS["max_steps"]
    n_leds: int = CONSTANTS["n_leds"]
    n_triggers: int = CONSTANTS["n_triggers"]
    max_led_on_us: int = CONSTANTS["max_led_on_us"]
    min_gap_us: int = CONSTANTS["min_gap_us"]
    min_period_us: int = CONSTANTS["min_period_us"]
    max_plan_us: int = CONSTANTS["max_plan_us"]


DEFAULT_LIMITS = PlanLimits()


@dataclass(frozen=True)
class PlanStep:
    """One trigger slot.  led 0..149, or NO_LED (255) with level 0 for a dark frame."""

    led: int
    level: int
    settle_us: int
    exposure_us: int
    period_us: int
    trigger_mask: int

    def __post_init__(self) -> None:
        self.check(DEFAULT_LIMITS)

    @classmethod
    def dark(cls, settle_us: int, exposure_us: int, period_us: int, trigger_mask: int) -> "PlanStep":
        return cls(NO_LED, 0, settle_us, exposure_us, period_us, trigger_mask)

    @property
    def is_dark(self) -> bool:
        return self.led == NO_LED

    @property
    def lit_us(self) -> int:
        """How long the LED is on: settle + exposure."""
        return self.settle_us + self.exposure_us

    def check(self, limits: PlanLimits) -> None:
        """Raises PlanError naming the broken limit."""
        for name in ("led", "level", "settle_us", "exposure_us", "period_us", "trigger_mask"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                raise PlanError(f"plan step {name}={v!r} must be a non-negative integer")
        if self.is_dark:
            if self.level != 0:
                raise PlanError(f"a dark step (led={NO_LED}) must have level 0, not {self.level}")
        elif not self.led < limits.n_leds:
            raise PlanError(f"led {self.led} does not exist (0..{limits.n_leds - 1}, or {NO_LED} for dark)")
        elif not 1 <= self.level <= 255:
            raise PlanError(f"LED level {self.level} must be 1..255 (use led={NO_LED} for a dark frame)")
        if self.trigger_mask >> limits.n_triggers:
            raise PlanError(f"trigger_mask {self.trigger_mask:#x} names lines beyond {limits.n_triggers}")
        if self.exposure_us == 0 or self.exposure_us > 0xFFFFFFFF or self.settle_us > 0xFFFFFFFF:
            raise PlanError(f"exposure_us {self.exposure_us} must be 1..2^32-1 us")
        if self.lit_us >= limits.max_led_on_us:
            raise PlanError(f"settle_us + exposure_us = {self.lit_us} us reaches the firmware "
                            f"maximum LED on-time of {limits.max_led_on_us} us (it must stay below)")
        min_period = max(self.lit_us + limits.min_gap_us, limits.min_period_us)
        if self.period_us < min_period or self.period_us > 0xFFFFFFFF:
            raise PlanError(f"period_us {self.period_us} is below the {min_period} us this step needs "
                            f"(settle + exposure + {limits.min_gap_us} us gap, and at least "
                            f"{limits.min_period_us} us: the flash-rate cap)")


def plan_duration_us(steps: Iterable[PlanStep]) -> int:
    return sum(s.period_us for s in steps)


def validate_plan(steps: Sequence[PlanStep], limits: PlanLimits = DEFAULT_LIMITS) -> None:
    """Raises PlanError if the plan as a whole would be refused."""
    if not steps:
        raise PlanError("the plan has no steps")
    if len(steps) > limits.max_steps:
        raise PlanError(f"the plan has {len(steps)} steps; the firmware holds at most {limits.max_steps}")
    for i, s in enumerate(steps):
        try:
            s.check(limits)
        except PlanError as e:
            raise PlanError(f"step {i}: {e.message}") from None
    total = plan_duration_us(steps)
    if total > limits.max_plan_us:
        raise PlanError(f"the plan takes {total / 1e6:.2f} s; the firmware caps a sequence "
                        f"at {limits.max_plan_us / 1e6:.0f} s")


@dataclass(frozen=True)
class ScheduledStep:
    """The ticks at which one step's edges are due."""

    index: int
    start_tick: int    # LED on
    rise_tick: int     # triggers rise
    fall_tick: int     # triggers fall, LED off


def schedule(steps: Sequence[PlanStep], start_tick: int) -> list[ScheduledStep]:
    out, t0 = [], start_tick
    for i, s in enumerate(steps):
        out.append(ScheduledStep(i, t0, t0 + s.settle_us, t0 + s.lit_us))
        t0 += s.period_us
    return out
