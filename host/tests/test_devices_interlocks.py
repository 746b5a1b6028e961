"""Interlocks against a fake at the gpiod boundary (no GPIO chips here; gpio-sim cannot load).

``gpiod.request_lines`` is replaced by a fake request that records the
settings it was given (real ``gpiod.LineSettings``), reports line values as
``gpiod.line.Value`` and delivers scripted edge events with the attributes
of ``gpiod.EdgeEvent``.  If a gpio-sim chip exists on the machine, the
last test requests real lines on it (never on a real board's chip).
"""

from __future__ import annotations

import glob
import threading
from types import SimpleNamespace

import gpiod
import pytest
from gpiod.line import Bias, Edge, Value

from dome_host.devices.interlocks import InterlockConfig, Interlocks
from dome_host.errors import HardwareError

ESTOP, DOOR, TRIG = 3, 4, 7
RISING, FALLING = gpiod.EdgeEvent.Type.RISING_EDGE, gpiod.EdgeEvent.Type.FALLING_EDGE


class FakeRequest:
    def __init__(self, path, consumer, config):
        self.path, self.consumer, self.config = path, consumer, config
        self.lines = [line for key in config for line in (key if isinstance(key, tuple) else (key,))]
        self.offsets = list(self.lines)
        self.values = {ESTOP: Value.ACTIVE, DOOR: Value.ACTIVE}     # active_low: ACTIVE = safe
        self.events: list = []
        self.broken = False
        self.released = False
        FakeRequest.last = self

    def get_values(self, lines):
        if self.broken:
            raise OSError(19, "No such device")
        return [self.values[line] for line in lines]

    def wait_edge_events(self, timeout):
        if self.broken:
            raise OSError(19, "No such device")
        if not self.events:
            threading.Event().wait(min(timeout.total_seconds(), 0.05))
        return bool(self.events)

    def read_edge_events(self):
        out, self.events = self.events, []
        return out

    def release(self):
        self.released = True


def edge(offset, kind, seqno, t_ns=1_000):
    return SimpleNamespace(event_type=kind, timestamp_ns=t_ns, line_offset=offset, line_seqno=seqno,
                           global_seqno=seqno)


@pytest.fixture
def locks(monkeypatch):
    monkeypatch.setattr(gpiod, "request_lines", FakeRequest)
    lk = Interlocks(InterlockConfig(chip_path="/dev/gpiochip9", estop_line=ESTOP, door_line=DOOR,
                                    trigger_monitor_line=TRIG))
    yield lk
    lk.close()


def test_lines_are_requested_as_pulled_up_active_low_inputs_with_edges(locks):
    req = FakeRequest.last
    safety = req.config[(ESTOP, DOOR)]
    assert isinstance(safety, gpiod.LineSettings)
    assert safety.active_low and safety.bias == Bias.PULL_UP and safety.edge_detection == Edge.BOTH
    assert safety.debounce_period.total_seconds() == pytest.approx(0.005)
    assert req.config[TRIG].edge_detection == Edge.RISING
    assert req.path == "/dev/gpiochip9" and req.consumer == "facedome"


def test_state_reads_estop_and_door(locks):
    req = FakeRequest.last
    assert locks.state().safe
    req.values[DOOR] = Value.INACTIVE
    s = locks.state()
    assert s.door_closed is False and s.estop is False and not s.safe
    req.values[ESTOP] = Value.INACTIVE
    assert locks.state().estop is True


def test_an_unreadable_line_counts_as_estop_and_open_door(locks):
    FakeRequest.last.broken = True
    s = locks.state()
    assert s.estop and not s.door_closed and not s.readable and not s.safe
    ev = locks.wait_event(0.01)
    assert ev.line == "estop" and not ev.state.safe and locks.error is not None


def test_edges_come_back_as_events_and_callbacks(locks):
    req = FakeRequest.last
    seen = []
    locks.on_event(seen.append)
    assert locks.wait_event(0.01) is None
    req.values[ESTOP] = Value.INACTIVE
    req.events = [edge(ESTOP, RISING, 1, 500), edge(DOOR, FALLING, 1, 600)]
    first, second = locks.wait_event(0.5), locks.wait_event(0.5)
    assert (first.line, first.rising, first.timestamp_ns) == ("estop", True, 500)
    assert first.state.estop and second.line == "door"
    assert [e.line for e in seen] == ["estop", "door"]


def test_trigger_pulses_are_counted_and_lost_edges_noticed(locks):
    req = FakeRequest.last
    req.events = [edge(TRIG, RISING, n) for n in (1, 2, 3)]
    for _ in range(3):
        assert locks.wait_event(0.5).line == "trigger"
    assert locks.trigger_pulses == 3 and not locks.events_lost
    req.events = [edge(TRIG, RISING, 6)]                  # the kernel's buffer lost seqno 4 and 5
    locks.wait_event(0.5)
    assert locks.trigger_pulses == 6 and locks.events_lost
    locks.reset_trigger_count()
    assert locks.trigger_pulses == 0 and not locks.events_lost


def test_background_monitor_fires_callbacks(locks):
    got = threading.Event()
    locks.on_event(lambda ev: got.set() if ev.line == "door" else None)
    locks.start()
    FakeRequest.last.events = [edge(DOOR, RISING, 1)]
    assert got.wait(2.0)
    locks.stop()


def test_a_chip_that_cannot_be_requested_is_a_hardware_error(monkeypatch):
    def refuse(path, consumer, config):
        raise OSError(2, "No such file or directory")

    monkeypatch.setattr(gpiod, "request_lines", refuse)
    with pytest.raises(HardwareError, match="could not be requested"):
        Interlocks(InterlockConfig(chip_path="/dev/gpiochip0"))


def test_the_real_library_refuses_a_missing_chip():
    with pytest.raises(HardwareError):
        Interlocks(InterlockConfig(chip_path="/dev/gpiochip-none"))


def _gpio_sim_chips() -> list[str]:
    """Chips made by gpio-sim only: requesting lines on a real board's chip could drive hardware."""
    chips = []
    for path in sorted(glob.glob("/dev/gpiochip*")):
        try:
            with gpiod.Chip(path) as chip:
                if chip.get_info().label.startswith("gpio-sim"):
                    chips.append(path)
        except OSError:
            continue
    return chips


@pytest.mark.skipif(not _gpio_sim_chips(), reason="no gpio-sim chip (its kernel module cannot load here)")
def test_gpio_sim_lines_can_be_requested():
    lk = Interlocks(InterlockConfig(chip_path=_gpio_sim_chips()[0], estop_line=0, door_line=1))
    assert lk.state().readable
    lk.close()


def test_a_lab_rig_with_active_high_contacts_requests_pulled_down_active_high_lines(monkeypatch):
    from dome_host.rigs.lab import open_interlocks
    from dome_host.rigs.lab_config import InterlockLines

    monkeypatch.setattr(gpiod, "request_lines", FakeRequest)
    lk = open_interlocks(InterlockLines(chip="/dev/gpiochip2", estop_offset=ESTOP, door_offset=DOOR,
                                        active_level="high", debounce_us=2_000))
    try:
        safety = FakeRequest.last.config[(ESTOP, DOOR)]
        assert not safety.active_low and safety.bias == Bias.PULL_DOWN
        assert safety.debounce_period.total_seconds() == pytest.approx(0.002)
        assert FakeRequest.last.path == "/dev/gpiochip2" and lk.state().safe
    finally:
        lk.close()
