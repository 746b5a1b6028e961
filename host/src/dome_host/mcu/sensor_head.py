"""The fiber sensor head as the controller drives it: suction and source LED.

:class:`McuSensorHead` implements ``fiber_sensor.sequence.HeadProtocol``
(``wait_settled``, ``source_on``, ``source_off``, ``vacuum_ok``) over an
:class:`~dome_host.mcu.link.McuLink`.  The loop itself runs in the
firmware (core/pump.c): the host sets a setpoint and waits for the
``pump_event`` the MCU sends when the vacuum has settled, leaked or was
lost.  A leak or loss also latches a shutdown in the firmware (pump off,
vent open), so ``vacuum_ok`` is False from then on whatever the host does.
Pressures are kPa of vacuum; the wire carries kPa x 100.
"""

from __future__ import annotations

import queue
import time
from dataclasses import dataclass

from dome_host.errors import HardwareError, SafetyShutdown
from dome_host.mcu.link import McuLink
from dome_host.protocol.dictionary import CONSTANTS, PUMP_EVENTS, PUMP_STATES

VACUUM_LIMIT_KPA = CONSTANTS["vacuum_limit_kpa_x100"] / 100
MAX_SETPOINT_KPA = CONSTANTS["max_setpoint_kpa_x100"] / 100


@dataclass(frozen=True)
class PumpStatus:
    vacuum_kpa: float
    setpoint_kpa: float
    tolerance_kpa: float
    pwm: float            # 0..1
    state: str            # idle / pumping / settled / leak
    vent_open: bool
    source_level: int


def _x100(kpa: float, what: str, hi: float) -> int:
    v = int(round(kpa * 100))
    if not 1 <= v <= hi * 100:
        raise ValueError(f"{what} {kpa} kPa outside 0.01..{hi} kPa (firmware limit)")
    return v


class McuSensorHead:
    """Suction membrane and fiber source LED behind the controller link."""

    def __init__(self, link: McuLink, setpoint_kpa: float = 5.0, tolerance_kpa: float = 0.3,
                 settle_ms: int = 500, source_level: int = 255):
        self.link = link
        self.setpoint_kpa, self.tolerance_kpa = setpoint_kpa, tolerance_kpa
        self.settle_ms, self.source_level = settle_ms, source_level
        self._events = link.subscribe("pump_event")
        self.last_event: str | None = None

    def pump_set(self, setpoint_kpa: float | None = None, tolerance_kpa: float | None = None,
                 settle_ms: int | None = None) -> None:
        sp = self.setpoint_kpa if setpoint_kpa is None else setpoint_kpa
        tol = self.tolerance_kpa if tolerance_kpa is None else tolerance_kpa
        self._drain()
        self.link.call("pump_set", setpoint_kpa_x100=_x100(sp, "setpoint", MAX_SETPOINT_KPA),
                       tolerance_kpa_x100=_x100(tol, "tolerance", CONSTANTS["max_tolerance_kpa_x100"] / 100),
                       settle_ms=self.settle_ms if settle_ms is None else settle_ms)

    def pump_off(self) -> None:
        """Pump off, vent open.  A latched shutdown has already done both, so its refusal is success."""
        try:
            self.link.call("pump_off")
        except SafetyShutdown:
            pass

    def status(self) -> PumpStatus:
        r = self.link.call("pump_status")
        return PumpStatus(vacuum_kpa=r["vacuum_kpa_x100"] / 100, setpoint_kpa=r["setpoint_kpa_x100"] / 100,
                          tolerance_kpa=r["tolerance_kpa_x100"] / 100,
                          pwm=r["pwm"] / CONSTANTS["pump_pwm_max"],
                          state=PUMP_STATES.get(r["state"], f"unknown({r['state']})"),
                          vent_open=bool(r["vent_open"]), source_level=r["source_level"])

    # ---- fiber_sensor.sequence.HeadProtocol

    def wait_settled(self, timeout_s: float) -> bool:
        """Starts the pump if idle and waits for `settled`; False on leak or timeout."""
        if self.status().state not in ("pumping", "settled"):
            self.pump_set()
        elif self.status().state == "settled":
            return True
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                msg = self._events.get(timeout=left)
            except queue.Empty:
                break
            self.last_event = PUMP_EVENTS.get(msg.fields["event"], ("unknown", ""))[0]
            if self.last_event == "settled":
                return True
            if self.last_event in ("leak", "lost"):
                return False
        return self.status().state == "settled"

    def source_on(self) -> None:
        self.link.call("source_led", level=self.source_level)

    def source_off(self) -> None:
        """Source LED off; in a latched shutdown it already is, so the refusal is success."""
        try:
            self.link.call("source_led", level=0)
        except SafetyShutdown:
            pass

    def vacuum_ok(self) -> bool:
        try:
            return self.status().state == "settled"
        except HardwareError:
            return False

    def _drain(self) -> None:
        while True:
            try:
                self._events.get_nowait()
            except queue.Empty:
                return
