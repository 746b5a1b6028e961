"""The dome's simulated interlock chain: the door switch and the e-stop.

It implements what the host reads from ``dome_host.devices.interlocks``
(``state()`` and ``on_event(callback)``, with the same state and event
shapes), so the capture's interlock guard is tested as it runs on hardware.
Tests open the door or press the e-stop with :meth:`set`.
"""

from __future__ import annotations

import threading
import time

from dome_host.devices.interlocks import InterlockEvent, InterlockState


class SimInterlocks:
    def __init__(self):
        self._state = InterlockState(estop=False, door_closed=True)
        self._callbacks: list = []
        self._lock = threading.Lock()

    def state(self) -> InterlockState:
        with self._lock:
            return self._state

    def on_event(self, callback) -> None:
        self._callbacks.append(callback)

    def set(self, estop: bool | None = None, door_closed: bool | None = None) -> None:
        """Change the chain as a person at the dome would, and report the edge."""
        with self._lock:
            old = self._state
            self._state = InterlockState(estop=old.estop if estop is None else estop,
                                         door_closed=old.door_closed if door_closed is None else door_closed)
            new = self._state
        line = "estop" if new.estop != old.estop else "door"
        rising = new.estop if line == "estop" else not new.door_closed
        event = InterlockEvent(line=line, rising=rising, timestamp_ns=time.monotonic_ns(), state=new)
        for cb in list(self._callbacks):
            cb(event)
