"""The sensor head through the real native firmware, in real time: the
firmware's PI loop pulls the simulated membrane (firmware/sim/plant.c) to
its setpoint, reports settled, and latches a shutdown with the vent open
when a leak is injected (sim_leak) or appears at a set time (--leak-at-ms)."""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import time

import pytest

from dome_host.errors import HardwareError, SafetyShutdown
from dome_host.mcu import McuLink, McuSensorHead
from dome_host.mcu.sensor_head import VACUUM_LIMIT_KPA

FIRMWARE = pathlib.Path(os.environ.get("FACEDOME_FIRMWARE",
                                       "/work/main/build/firmware/native/facedome-fw"))
pytestmark = pytest.mark.skipif(not FIRMWARE.is_file(), reason=f"native firmware not built at {FIRMWARE}")


@pytest.fixture
def fw(tmp_path, request):
    extra = getattr(request, "param", [])
    trace = tmp_path / "pins.trace"
    proc = subprocess.Popen([str(FIRMWARE), "--link", str(tmp_path / "mcu.link"), "--trace", str(trace),
                             *extra], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().startswith("link: ")
    link = McuLink.open_serial(str(tmp_path / "mcu.link"))
    link.start_heartbeat(0.1)
    yield link, trace
    link.close()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=5) == 0


def kinds(trace: pathlib.Path, kind: str) -> list[list[str]]:
    return [ln.split() for ln in trace.read_text().splitlines()[1:] if ln.split()[1] == kind]


def test_settles_and_holds(fw):
    link, trace = fw
    head = McuSensorHead(link, setpoint_kpa=5.0, tolerance_kpa=0.3, settle_ms=300)
    st = head.status()
    assert st.state == "idle" and st.vent_open and st.pwm == 0
    t0 = time.monotonic()
    assert head.wait_settled(timeout_s=3.0)
    assert time.monotonic() - t0 < 1.5          # plant + PI: ~0.3 s to reach, 0.3 s settle
    st = head.status()
    assert st.state == "settled" and not st.vent_open and abs(st.vacuum_kpa - 5.0) <= 0.3
    assert head.vacuum_ok()
    head.source_on()
    assert head.status().source_level == 255
    head.source_off()
    head.pump_off()
    st = head.status()
    assert st.state == "idle" and st.vent_open and st.pwm == 0
    assert [e[2] for e in kinds(trace, "VALVE")] == ["1", "0", "1"]
    assert [e[2] for e in kinds(trace, "SRC")] == ["0", "255", "0"]
    vac = [int(e[2]) for e in kinds(trace, "VAC")]
    assert max(vac) <= 550 and max(vac) < VACUUM_LIMIT_KPA * 100
    ticks = [int(e[0]) for e in kinds(trace, "VAC")]
    assert min(b - a for a, b in zip(ticks, ticks[1:])) >= 4000   # never faster than the loop


def test_injected_leak_latches_shutdown_with_vent_open(fw):
    link, trace = fw
    head = McuSensorHead(link, settle_ms=200)
    shutdowns = link.subscribe("shutdown")
    assert head.wait_settled(timeout_s=3.0)
    link.call("sim_leak", leak_permille=1000)
    assert shutdowns.get(timeout=2.0).fields["reason"] == 9      # vacuum_lost
    assert head.last_event is None or head.last_event == "settled"
    assert not head.vacuum_ok()
    st = head.status()
    assert st.state == "leak" and st.vent_open and st.pwm == 0
    with pytest.raises(SafetyShutdown, match="vacuum_lost"):
        head.pump_set()
    assert kinds(trace, "SHUTDOWN")[-1][2] == "vacuum_lost"
    assert kinds(trace, "VALVE")[-1][2] == "1" and kinds(trace, "PUMP")[-1][2] == "0"
    link.clear_shutdown()
    head.pump_off()
    assert head.status().state == "idle"


@pytest.mark.parametrize("fw", [["--leak-at-ms", "0"]], indirect=True)
def test_unsealed_membrane_is_a_leak(fw):
    link, trace = fw
    head = McuSensorHead(link, settle_ms=100)
    t0 = time.monotonic()
    assert not head.wait_settled(timeout_s=6.0)
    assert head.last_event == "leak"
    assert 4.0 <= time.monotonic() - t0 < 6.0      # reach timeout 4 s + settle_ms
    assert head.status().state == "leak"
    assert kinds(trace, "SHUTDOWN")[-1][2] == "pump_leak"


def test_setpoint_above_the_cap_is_refused(fw):
    link, _ = fw
    with pytest.raises(ValueError, match="firmware limit"):
        McuSensorHead(link).pump_set(9.0)
    with pytest.raises(HardwareError, match="out of range"):
        link.call("pump_set", setpoint_kpa_x100=1000, tolerance_kpa_x100=10, settle_ms=100)
