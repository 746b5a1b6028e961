"""Mapping between the MCU clock and host time.

Each sample is one get_clock round trip: the MCU's tick is taken to belong
to the midpoint of the host's send and receive times, which is wrong by at
most half the round-trip time.  So only the lowest-RTT samples are kept,
and a straight line tick = a * (t - t_ref) + b is fitted to them: a is the
MCU's tick rate seen on the host clock (its drift), b the offset.
"""

from __future__ import annotations

import statistics
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Protocol

from dome_host.protocol.dictionary import CONSTANTS

MAX_SLOPE_SE_PPM = 20.0


class TimedCaller(Protocol):
    """What the clock fit needs of a link (``McuLink`` is one): a call with its host send/receive times."""

    def call_timed(self, command: str, **fields) -> tuple[dict, float, float]: ...


@dataclass(frozen=True)
class ClockSample:
    host_time: float   # midpoint of the round trip, time.monotonic() seconds
    tick: int
    rtt_s: float


class ClockSync:
    """Running linear fit of MCU tick against host monotonic time."""

    def __init__(self, tick_hz: int = CONSTANTS["tick_hz"], window: int = 64,
                 keep_fraction: float = 0.5):
        self.tick_hz = tick_hz
        self.keep_fraction = keep_fraction
        self._samples: deque[ClockSample] = deque(maxlen=window)
        self._lock = threading.Lock()
        self._t_ref = 0.0
        self._a = float(tick_hz)   # ticks per host second
        self._b = 0.0              # tick at t_ref
        self._kept: list[ClockSample] = []
        self._fitted = False

    def add_sample(self, t_send: float, t_recv: float, tick: int) -> None:
        with self._lock:
            self._samples.append(ClockSample((t_send + t_recv) / 2, tick, t_recv - t_send))
            self._fit()

    def sync(self, link: TimedCaller, n: int = 16) -> dict:
        """Takes n get_clock round trips and refits; returns .quality."""
        for _ in range(n):
            reply, t_send, t_recv = link.call_timed("get_clock")
            self.add_sample(t_send, t_recv, reply["tick"])
        return self.quality

    def _fit(self) -> None:
        samples = sorted(self._samples, key=lambda s: s.rtt_s)
        kept = samples[:max(3, int(len(samples) * self.keep_fraction))]
        self._kept = kept
        self._t_ref = kept[0].host_time
        xs = [s.host_time - self._t_ref for s in kept]
        ys = [float(s.tick) for s in kept]
        mx, my = statistics.fmean(xs), statistics.fmean(ys)
        sxx = sum((x - mx) ** 2 for x in xs)
        # Fit the rate only where the data pin it down: a slope whose
        # standard error is above MAX_SLOPE_SE_PPM (few samples, short span,
        # a loaded host) is noise, and the nominal rate is the better guess.
        self._a = float(self.tick_hz)
        if len(kept) >= 4 and sxx > 0:
            a = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx
            b = my - a * mx
            ss = sum((y - (a * x + b)) ** 2 for x, y in zip(xs, ys))
            se_ppm = (ss / (len(kept) - 2) / sxx) ** 0.5 / self.tick_hz * 1e6
            if se_ppm < MAX_SLOPE_SE_PPM:
                self._a = a
        self._b = my - self._a * mx
        self._fitted = True

    @property
    def synced(self) -> bool:
        return self._fitted

    def host_to_mcu(self, t: float) -> int:
        with self._lock:
            return int(round(self._a * (t - self._t_ref) + self._b))

    def mcu_to_host(self, tick: int) -> float:
        with self._lock:
            return self._t_ref + (tick - self._b) / self._a

    def now_tick(self) -> int:
        return self.host_to_mcu(time.monotonic())

    @property
    def quality(self) -> dict:
        """rms_us: fit residual; rtt_us: median kept round trip; drift_ppm."""
        with self._lock:
            if not self._kept:
                return {"rms_us": float("nan"), "rtt_us": float("nan"), "drift_ppm": float("nan"),
                        "n_samples": 0}
            res = [(s.tick - (self._a * (s.host_time - self._t_ref) + self._b)) * 1e6 / self.tick_hz
                   for s in self._kept]
            return {
                "rms_us": (sum(r * r for r in res) / len(res)) ** 0.5,
                "rtt_us": statistics.median(s.rtt_s for s in self._kept) * 1e6,
                "drift_ppm": (self._a / self.tick_hz - 1.0) * 1e6,
                "n_samples": len(self._samples),
            }
