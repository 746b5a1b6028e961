"""GPIO interlocks through libgpiod v2: e-stop chain, door switch, trigger monitor.

Wiring and the safe-by-default policy
-------------------------------------
E-stop and door are normally-closed contacts to ground with the line's
pull-up on: a released e-stop and a closed door pull the line low, so the
lines are requested ``active_low`` and ACTIVE reads as *safe*.  A pressed
e-stop, an open door, a cut wire or an unplugged connector all read high,
INACTIVE, unsafe.  A line that cannot be read at all (chip gone, request
released, kernel error) counts as e-stop pressed and door open: the host
never lights the dome on a guess.  The firmware's own e-stop input and
watchdog stay the primary safety path; these lines let the host refuse to
start and tell the technician why.

The trigger monitor is an input tapped off one camera trigger line; its
rising edges are counted so the host can check the controller fired as many
triggers as it reported.  The kernel's per-line event sequence numbers show
when its event buffer overflowed; the count then includes the lost edges and
``events_lost`` is set.

Verified here only against a fake at the gpiod boundary: this sandbox has no
GPIO chips and cannot load gpio-sim.
"""

from __future__ import annotations

import collections
import threading
from dataclasses import dataclass
from datetime import timedelta
from typing import Callable

from dome_host.errors import HardwareError

LineId = int | str          # a line offset on the chip, or its name from the device tree


@dataclass(frozen=True)
class InterlockConfig:
    chip_path: str = "/dev/gpiochip0"
    estop_line: LineId = 0
    door_line: LineId = 1
    trigger_monitor_line: LineId | None = None
    debounce_us: int = 5_000           # contact bounce of the e-stop and door switches
    active_low: bool = True            # the safe (closed) contact pulls the line low
    consumer: str = "facedome"


@dataclass(frozen=True)
class InterlockState:
    estop: bool                 # True: e-stop pressed, chain open, or unreadable
    door_closed: bool           # False: door open, wire cut, or unreadable
    readable: bool = True

    @property
    def safe(self) -> bool:
        return self.readable and not self.estop and self.door_closed


UNSAFE = InterlockState(estop=True, door_closed=False, readable=False)


@dataclass(frozen=True)
class InterlockEvent:
    line: str                   # "estop", "door" or "trigger"
    rising: bool                # the physical edge (a rising e-stop line means pressed)
    timestamp_ns: int           # kernel CLOCK_MONOTONIC of the edge
    state: InterlockState       # the interlock state read right after the edge


def _gpiod():
    try:
        import gpiod
        from gpiod.line import Bias, Direction, Edge
    except ImportError as exc:
        raise HardwareError(f"the libgpiod v2 Python bindings are not available: {exc}",
                            hint="install gpiod>=2 in the environment") from exc
    return gpiod, Bias, Direction, Edge


class Interlocks:
    """E-stop, door and trigger-monitor inputs on one GPIO chip."""

    def __init__(self, config: InterlockConfig = InterlockConfig()):
        self.config = config
        gpiod, Bias, Direction, Edge = _gpiod()
        debounce = timedelta(microseconds=config.debounce_us)
        safety = gpiod.LineSettings(direction=Direction.INPUT, edge_detection=Edge.BOTH, bias=Bias.PULL_UP if config.active_low else Bias.PULL_DOWN,
                                    active_low=config.active_low, debounce_period=debounce)
        lines: dict = {(config.estop_line, config.door_line): safety}
        if config.trigger_monitor_line is not None:
            lines[config.trigger_monitor_line] = gpiod.LineSettings(direction=Direction.INPUT,
                                                                    edge_detection=Edge.RISING)
        try:
            self._req = gpiod.request_lines(config.chip_path, consumer=config.consumer, config=lines)
        except (OSError, ValueError) as exc:
            raise HardwareError(f"the interlock lines on {config.chip_path} could not be requested: {exc}",
                                hint="check the chip path and line offsets (gpioinfo), and that no other "
                                     "program holds the lines") from exc
        offsets = dict(zip(self._req.lines, self._req.offsets))
        self._names = {offsets[config.estop_line]: "estop", offsets[config.door_line]: "door"}
        if config.trigger_monitor_line is not None:
            self._names[offsets[config.trigger_monitor_line]] = "trigger"
        self._rising = gpiod.EdgeEvent.Type.RISING_EDGE
        self._active = gpiod.line.Value.ACTIVE
        self._pending: collections.deque[InterlockEvent] = collections.deque()
        self._callbacks: list[Callable[[InterlockEvent], None]] = []
        self._last_seqno: dict[int, int] = {}
        self._lock = threading.Lock()
        self._monitor: threading.Thread | None = None
        self._stop = threading.Event()
        self.trigger_pulses = 0
        self.events_lost = False
        self.error: Exception | None = None      # what broke the event wait, if anything did

    def state(self) -> InterlockState:
        """Read e-stop and door now; anything unreadable reads as unsafe."""
        try:
            estop_ok, door_ok = self._req.get_values([self.config.estop_line, self.config.door_line])
        except Exception:       # noqa: BLE001 - any failure to read is, by policy, an open interlock
            return UNSAFE
        return InterlockState(estop=estop_ok != self._active, door_closed=door_ok == self._active)

    def on_event(self, callback: Callable[[InterlockEvent], None]) -> None:
        """Call ``callback(event)`` for every edge, from the thread that reads the events."""
        self._callbacks.append(callback)

    def reset_trigger_count(self) -> None:
        with self._lock:
            self.trigger_pulses, self.events_lost = 0, False

    def wait_event(self, timeout_s: float) -> InterlockEvent | None:
        """The next edge on any interlock line, or None after ``timeout_s``.

        An error while waiting is reported as an e-stop event with the unsafe
        state, so a caller blocked here learns that the lines went away.
        """
        with self._lock:
            if not self._pending:
                self._read(timeout_s)
            return self._pending.popleft() if self._pending else None

    def _read(self, timeout_s: float) -> None:
        try:
            if not self._req.wait_edge_events(timedelta(seconds=timeout_s)):
                return
            events = self._req.read_edge_events()
        except Exception as exc:  # noqa: BLE001 - see the policy in the module docstring
            self._emit(InterlockEvent("estop", True, 0, UNSAFE))
            self._stop.set()
            self.error = exc
            return
        for ev in events:
            name = self._names.get(ev.line_offset)
            if name is None:
                continue
            last = self._last_seqno.get(ev.line_offset)
            gap = ev.line_seqno - last - 1 if last is not None else 0
            self._last_seqno[ev.line_offset] = ev.line_seqno
            if gap > 0:
                self.events_lost = True
            rising = ev.event_type == self._rising
            if name == "trigger":
                self.trigger_pulses += 1 + max(gap, 0)
            self._emit(InterlockEvent(name, rising, int(ev.timestamp_ns), self.state()))

    def _emit(self, event: InterlockEvent) -> None:
        self._pending.append(event)
        for callback in self._callbacks:
            callback(event)

    def start(self) -> None:
        """Read events on a background thread so callbacks fire without anyone waiting.

        While it runs, events go to the callbacks; do not also call :meth:`wait_event`.
        """
        if self._monitor is not None:
            return
        self._stop.clear()

        def run() -> None:
            while not self._stop.is_set():
                self.wait_event(0.1)

        self._monitor = threading.Thread(target=run, daemon=True, name="interlocks")
        self._monitor.start()

    def stop(self) -> None:
        self._stop.set()
        if self._monitor is not None:
            self._monitor.join(timeout=1.0)
        self._monitor = None

    def close(self) -> None:
        self.stop()
        try:
            self._req.release()
        except Exception:       # noqa: BLE001 - a chip already gone is released
            pass


def describe_interlocks(state) -> str:
    """An interlock chain's state in plain words (a guard's refusal, a rig check's line)."""
    if not getattr(state, "readable", True):
        return "the interlock lines cannot be read"
    parts = []
    if state.estop:
        parts.append("the e-stop is pressed")
    if not state.door_closed:
        parts.append("the dome door is open")
    return " and ".join(parts) or "the interlocks are safe"
