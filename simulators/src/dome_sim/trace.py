"""Following the native firmware's pin-event trace, as the dome's wiring would.

The simulated cameras do not learn from the host what was lit: they read the
controller's own pin changes (``--trace`` of the native firmware), so a wrong
schedule or a firmware bug shows up as wrong images.  Trace format (written
by ``firmware/ports/native``)::

    # facedome pin trace v1 tick_hz=1000000
    <tick> LED <channel> <level>        level 0 = off
    <tick> TRIG <mask hex> <1|0>        rising / falling edges of trigger lines
    <tick> SHUTDOWN <reason>

Unknown kinds are ignored, so the firmware may add pump and valve lines.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass


@dataclass(frozen=True)
class Exposure:
    """One trigger pulse on one line, and the light that fell during it."""

    line: int
    start_tick: int
    end_tick: int
    doses: tuple            # ((channel, level/255 x overlap in seconds), ...)


class TraceFollower(threading.Thread):
    """Tails a trace file and calls ``listener(exposure)`` at each trigger's falling edge."""

    def __init__(self, path: str, tick_hz: int = 1_000_000):
        super().__init__(daemon=True, name="trace-follower")
        self.path, self.tick_hz = path, tick_hz
        self._listeners: dict[int, list] = {}
        self._halt = threading.Event()
        self._led_on: dict[int, tuple[int, int]] = {}      # channel -> (level, on_tick)
        self._intervals: list = []                          # (channel, level, on, off), recent
        self._rise: dict[int, int] = {}
        self.shutdowns: list = []
        self.lines_read = 0

    def listen(self, line: int, listener) -> None:
        self._listeners.setdefault(line, []).append(listener)

    def stop(self) -> None:
        self._halt.set()

    def run(self) -> None:
        while not os.path.exists(self.path) and not self._halt.is_set():
            time.sleep(0.01)
        with open(self.path) as fh:
            buf = ""
            while not self._halt.is_set():
                chunk = fh.readline()
                if not chunk:
                    time.sleep(0.002)
                    continue
                buf += chunk
                if not buf.endswith("\n"):
                    continue            # a line still being written
                line, buf = buf.strip(), ""
                if line and not line.startswith("#"):
                    self.lines_read += 1
                    self._handle(line.split())

    def _handle(self, parts: list[str]) -> None:
        try:
            tick, kind = int(parts[0]), parts[1]
        except (IndexError, ValueError):
            return
        if kind == "LED":
            channel, level = int(parts[2]), int(parts[3])
            if level > 0:
                self._led_on[channel] = (level, tick)
            elif channel in self._led_on:
                lvl, on = self._led_on.pop(channel)
                self._intervals.append((channel, lvl, on, tick))
                del self._intervals[:-64]
        elif kind == "TRIG":
            mask, rising = int(parts[2], 16), parts[3] == "1"
            for line in range(16):
                if not mask >> line & 1:
                    continue
                if rising:
                    self._rise[line] = tick
                elif line in self._rise:
                    self._emit(line, self._rise.pop(line), tick)
        elif kind == "SHUTDOWN":
            self.shutdowns.append((tick, parts[2] if len(parts) > 2 else "?"))
            for channel in list(self._led_on):
                lvl, on = self._led_on.pop(channel)
                self._intervals.append((channel, lvl, on, tick))

    def _emit(self, line: int, start: int, end: int) -> None:
        doses = []
        spans = list(self._intervals) + [(ch, lvl, on, end) for ch, (lvl, on) in self._led_on.items()]
        for channel, level, on, off in spans:
            overlap = min(off, end) - max(on, start)
            if overlap > 0:
                doses.append((channel, level / 255.0 * overlap / self.tick_hz))
        exp = Exposure(line, start, end, tuple(doses))
        for listener in self._listeners.get(line, ()):
            listener(exp)
