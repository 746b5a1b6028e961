"""The controller (MCU) driver: link, clock mapping, sequencer plans, sensor head.

Transports: pyserial (``McuLink.open_serial``), USB HID
(``transport_hid.HidPort``, ``McuLink.open_hid``) and CAN
(``transport_can.CanPort``, ``McuLink.open_can``); they are imported on use,
so hidapi and python-can load only where they are needed.
"""

from dome_host.mcu.clock_sync import ClockSync
from dome_host.mcu.link import Identity, McuLink, Message, shutdown_text
from dome_host.mcu.plan import (
    NO_LED, PlanError, PlanLimits, PlanStep, ScheduledStep, plan_duration_us, schedule, validate_plan,
)
from dome_host.mcu.sensor_head import McuSensorHead, PumpStatus

__all__ = [
    "ClockSync", "Identity", "McuLink", "Message", "shutdown_text",
    "NO_LED", "PlanError", "PlanLimits", "PlanStep", "ScheduledStep",
    "plan_duration_us", "schedule", "validate_plan", "McuSensorHead", "PumpStatus",
]
