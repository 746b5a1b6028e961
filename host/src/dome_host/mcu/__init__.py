"""The controller (MCU) driver: link, clock mapping and sequencer plans."""

from dome_host.mcu.clock_sync import ClockSync
from dome_host.mcu.link import Identity, McuLink, Message, shutdown_text
from dome_host.mcu.plan import (
    NO_LED, PlanError, PlanLimits, PlanStep, ScheduledStep, plan_duration_us, schedule, validate_plan,
)

__all__ = [
    "ClockSync", "Identity", "McuLink", "Message", "shutdown_text",
    "NO_LED", "PlanError", "PlanLimits", "PlanStep", "ScheduledStep",
    "plan_duration_us", "schedule", "validate_plan",
]
