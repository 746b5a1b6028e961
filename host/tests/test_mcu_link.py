"""McuLink against the real native firmware over a pseudo-terminal.

The firmware is the built build/firmware/native/facedome-fw (or
$FACEDOME_FIRMWARE).  Its ticks are CLOCK_MONOTONIC microseconds, but the
tests only rely on that where they say so.
"""

from __future__ import annotations

import os
import pathlib
import queue
import random
import signal
import subprocess
import time

import pytest

from dome_host.errors import SafetyShutdown
from dome_host.mcu import McuLink, PlanStep, schedule
from dome_host.protocol.dictionary import PROTOCOL_VERSION, SCHEMA_HASH

FIRMWARE = pathlib.Path(os.environ.get("FACEDOME_FIRMWARE",
                                       "/work/main/build/firmware/native/facedome-fw"))

pytestmark = pytest.mark.skipif(
    not FIRMWARE.is_file(),
    reason=f"native firmware not built at {FIRMWARE} (run: make firmware, or set FACEDOME_FIRMWARE)")

# The native port wakes from ppoll() 60-130 us late on an idle machine, but
# several ms late when the CI host is oversubscribed (seen: 6.8 ms with two
# busy processes on two cores); 15 ms is "on time" for these tests.  The
# exact-tick check is the cmocka sequencer test on a fake clock.
EDGE_TOLERANCE_US = 15_000


class Firmware:
    def __init__(self, tmp: pathlib.Path):
        self.link_path = tmp / "mcu.link"
        self.trace_path = tmp / "pins.trace"
        self.proc = subprocess.Popen(
            [str(FIRMWARE), "--link", str(self.link_path), "--trace", str(self.trace_path)],
            stdout=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline()
        assert line.startswith("link: /dev/pts/"), line
        self.pts = line.split(": ", 1)[1].strip()
        assert os.path.realpath(self.link_path) == self.pts

    def trace(self) -> list[list[str]]:
        lines = self.trace_path.read_text().splitlines()
        assert lines[0] == "# facedome pin trace v1 tick_hz=1000000"
        return [ln.split() for ln in lines[1:]]

    def stop(self) -> int:
        self.proc.send_signal(signal.SIGTERM)
        return self.proc.wait(timeout=5)


@pytest.fixture
def fw(tmp_path):
    f = Firmware(tmp_path)
    yield f
    if f.proc.poll() is None:
        assert f.stop() == 0


@pytest.fixture
def link(fw):
    lk = McuLink.open_serial(str(fw.link_path))
    yield lk
    lk.close()


def test_identify(link):
    ident = link.identify()
    assert ident.protocol_version == PROTOCOL_VERSION
    assert ident.schema_hash == SCHEMA_HASH
    assert ident.reset_cause == "power_on"
    assert ident.tick_hz == 1_000_000 and ident.n_leds == 150 and ident.n_triggers == 16
    assert ident.heartbeat_timeout_ms == 1000


def test_clock_sync_quality(link):
    # Idle machine: rtt ~20 us, rms < 1 us.  The bounds leave room for a
    # loaded CI host (seen: rtt 1.3 ms, rms 0.7 ms with two busy processes).
    q = link.clock.sync(link, n=40)
    assert q["rtt_us"] < 5000, q
    assert q["rms_us"] < 2000, q
    time.sleep(0.2)
    q = link.clock.sync(link, n=40)
    assert abs(q["drift_ppm"]) < 200, q     # same oscillator: any drift is fit noise
    # Native port only: its ticks are CLOCK_MONOTONIC, which time.monotonic reads.
    assert abs(link.clock.now_tick() - time.monotonic() * 1e6) < 5000


def steps_2_lines():
    masks = [0x0001, 0x0002, 0x0003]
    return [PlanStep(led=10 + k, level=200, settle_us=2000 + 100 * k, exposure_us=8000,
                     period_us=40_000, trigger_mask=masks[k % 3]) for k in range(10)]


def test_ten_step_plan(link, fw):
    link.identify()
    link.clock.sync(link, n=24)
    steps = steps_2_lines()
    link.upload_plan(steps)
    reports, done = link.subscribe("frame_report"), link.subscribe("plan_done")
    link.start_heartbeat(0.1)
    start = link.clock.now_tick() + 100_000
    link.start_plan(start)
    got = [reports.get(timeout=2.0) for _ in range(10)]
    assert done.get(timeout=1.0).fields == {"n_steps": 10}
    link.stop_heartbeat()
    assert reports.empty()

    sched = schedule(steps, start)
    for k, (msg, s, st) in enumerate(zip(got, sched, steps)):
        f = msg.fields
        assert f["step"] == k and f["trigger_mask"] == st.trigger_mask
        assert abs(f["start_tick"] - s.rise_tick) < EDGE_TOLERANCE_US
        assert abs(f["end_tick"] - s.fall_tick) < EDGE_TOLERANCE_US
        assert f["end_tick"] - f["start_tick"] >= st.exposure_us - 1000
        # the report is sent after the fall, so it arrives after it
        assert msg.host_time >= link.clock.mcu_to_host(f["end_tick"]) - 0.002

    ev = fw.trace()
    rises = [(int(t), int(m, 16)) for t, kind, m, edge in (e for e in ev if e[1] == "TRIG") if edge == "1"]
    falls = [(int(t), int(m, 16)) for t, kind, m, edge in (e for e in ev if e[1] == "TRIG") if edge == "0"]
    assert [m for _, m in rises] == [s.trigger_mask for s in steps]
    assert [m for _, m in falls] == [s.trigger_mask for s in steps]
    # Trace and report name the same ticks: both are the tick the pin changed.
    assert [t for t, _ in rises] == [m.fields["start_tick"] for m in got]
    assert [t for t, _ in falls] == [m.fields["end_tick"] for m in got]
    leds = [(int(e[0]), int(e[2]), int(e[3])) for e in ev if e[1] == "LED"]
    assert [(ch, lvl) for _, ch, lvl in leds] == [p for st in steps for p in ((st.led, 200), (st.led, 0))]
    for k, s in enumerate(sched):
        on, off = leds[2 * k][0], leds[2 * k + 1][0]
        assert abs(on - s.start_tick) < EDGE_TOLERANCE_US
        assert off == falls[k][0]
    assert not any(e[1] == "SHUTDOWN" for e in ev)


def test_heartbeat_loss_shuts_down_dark(link, fw):
    link.identify()
    link.clock.sync(link, n=16)
    shutdowns = link.subscribe("shutdown")
    steps = [PlanStep(led=k, level=255, settle_us=1000, exposure_us=200_000, period_us=240_000,
                      trigger_mask=0x0003) for k in range(20)]
    link.upload_plan(steps)
    link.start_heartbeat(0.05, timeout_ms=200)
    link.start_plan(link.clock.now_tick() + 20_000)
    time.sleep(0.1)
    link.stop_heartbeat()
    t_stop = time.monotonic()
    msg = shutdowns.get(timeout=2.0)
    assert msg.fields["reason"] == 1           # heartbeat_lost
    assert msg.host_time - t_stop < 0.2 + 0.1
    with pytest.raises(SafetyShutdown, match="heartbeat"):
        link.call("plan_clear")
    st = link.status()
    assert st["state"] == 2 and st["shutdown_reason"] == 1 and st["led"] == 255 and st["triggers"] == 0

    ev = fw.trace()
    sd = [i for i, e in enumerate(ev) if e[1] == "SHUTDOWN"]
    assert len(sd) == 1 and ev[sd[0]][2] == "heartbeat_lost"
    levels, trig = {}, 0
    for e in ev:
        if e[1] == "LED":
            levels[int(e[2])] = int(e[3])
        elif e[1] == "TRIG":
            trig = int(e[2], 16) if e[3] == "1" else 0
    assert all(v == 0 for v in levels.values()) and levels and trig == 0

    # Cleared only once the host heartbeat is back.
    link.call("heartbeat", timeout_ms=0)
    link.clear_shutdown()
    assert link.status()["state"] == 0


def test_garbage_never_lights_an_led(link, fw):
    rng = random.Random(7)
    for _ in range(20):
        junk = bytes(rng.choice([0x7E, rng.randrange(256)]) for _ in range(500))
        link.port.write(junk)
    time.sleep(0.2)
    link.port.write(b"\x7e")
    link.identify()
    assert link.status()["rx_errors"] > 0
    time.sleep(0.1)
    assert not any(e[1] in ("LED", "TRIG") for e in fw.trace())


class LossyPort:
    """Drops every third frame the host writes, as a noisy cable might."""

    def __init__(self, port):
        self.port, self.n = port, 0

    def write(self, data):
        self.n += 1
        if self.n % 3 == 0:
            return len(data)
        return self.port.write(data)

    def read(self, n):
        return self.port.read(n)

    def close(self):
        self.port.close()


def test_retransmission_over_a_lossy_link(fw):
    import serial

    lk = McuLink(LossyPort(serial.Serial(str(fw.link_path), 1_000_000, timeout=0.05)))
    try:
        lk.identify()
        lk.upload_plan(steps_2_lines())
        assert lk.status()["n_steps"] == 10
        assert lk.retransmits > 0
    finally:
        lk.close()


def test_sigterm_turns_outputs_off_and_exits_zero(link, fw):
    link.identify()
    link.clock.sync(link, n=8)
    link.upload_plan([PlanStep(led=3, level=9, settle_us=0, exposure_us=200_000,
                               period_us=240_000, trigger_mask=1)])
    link.start_heartbeat(0.1)
    link.start_plan(link.clock.now_tick() + 10_000)
    time.sleep(0.1)
    assert fw.stop() == 0
    ev = fw.trace()
    assert ev[-1][1:] in (["LED", "3", "0"], ["TRIG", "0001", "0"])
    assert [e[1:] for e in ev if e[1] == "LED"][-1] == ["LED", "3", "0"]
