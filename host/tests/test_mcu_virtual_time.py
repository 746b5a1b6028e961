"""The native firmware in --virtual-time: ticks jump from event to event
while a plan or the pump runs and stand still while idle, so a run gives
the same ticks every time, whatever the host's pace.  The host heartbeat
is modelled on the MCU clock (sim_host_heartbeat): a wall-clock heartbeat
means nothing when 12 s of plan pass in a fraction of a second."""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import time

import pytest

from dome_host.mcu import McuLink, PlanStep, schedule

FIRMWARE = pathlib.Path(os.environ.get("FACEDOME_FIRMWARE",
                                       "/work/main/build/firmware/native/facedome-fw"))
pytestmark = pytest.mark.skipif(not FIRMWARE.is_file(), reason=f"native firmware not built at {FIRMWARE}")

PUMP_PERIOD_US = 4000      # 1 / pump_control_hz
HB_TIMEOUT_US = 1_000_000


@pytest.fixture
def vfw(tmp_path):
    trace = tmp_path / "pins.trace"
    proc = subprocess.Popen([str(FIRMWARE), "--virtual-time", "--link", str(tmp_path / "mcu.link"),
                             "--trace", str(trace)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().startswith("link: ")
    link = McuLink.open_serial(str(tmp_path / "mcu.link"))
    yield link, trace
    link.close()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=5) == 0


def two_pass_plan() -> list[PlanStep]:
    return [PlanStep(led=k % 150, level=255, settle_us=1000, exposure_us=(4000, 24000)[k // 150],
                     period_us=40_000, trigger_mask=0x0003) for k in range(300)]


def events(trace: pathlib.Path) -> list[list[str]]:
    return [ln.split() for ln in trace.read_text().splitlines()[1:]]


def test_idle_clock_stands_still(vfw):
    link, _ = vfw
    t1 = link.call("get_clock")["tick"]
    time.sleep(0.05)
    assert link.call("get_clock")["tick"] == t1 == 1_000_000


def test_two_pass_plan_fires_every_trigger_on_its_tick(vfw):
    link, trace = vfw
    link.identify()
    steps = two_pass_plan()
    link.upload_plan(steps)
    link.call("heartbeat", timeout_ms=0)
    link.call("sim_host_heartbeat", period_ms=100, count=140)    # 14 s for a 12 s plan
    done, reports = link.subscribe("plan_done"), link.subscribe("frame_report")
    now = link.call("get_clock")["tick"]
    start = now + 100_000
    t_wall = time.monotonic()
    link.start_plan(start)
    assert done.get(timeout=30).fields["n_steps"] == 300
    wall_s = time.monotonic() - t_wall
    sched = schedule(steps, start)
    ev = events(trace)
    rises = [int(e[0]) for e in ev if e[1] == "TRIG" and e[3] == "1"]
    falls = [int(e[0]) for e in ev if e[1] == "TRIG" and e[3] == "0"]
    assert rises == [s.rise_tick for s in sched]
    assert falls == [s.fall_tick for s in sched]
    got = [reports.get(timeout=1) for _ in range(300)]
    assert [m.fields["start_tick"] for m in got] == rises
    assert all(m.fields["flags"] == 0 for m in got)
    assert not any(e[1] == "SHUTDOWN" for e in ev)
    assert link.call("get_clock")["tick"] == start + 300 * 40_000
    assert wall_s < 12.0 / 4          # faster than real time, by far on an idle machine


def test_heartbeat_loss_turns_everything_off_in_time(vfw):
    link, trace = vfw
    link.upload_plan(two_pass_plan())
    link.call("heartbeat", timeout_ms=0)
    t_arm = link.call("get_clock")["tick"]
    link.call("sim_host_heartbeat", period_ms=100, count=30)     # the host "dies" 3 s in
    link.call("sim_clock_hold", hold=1)       # pump_set makes it busy: hold until all is set
    link.call("pump_set", setpoint_kpa_x100=500, tolerance_kpa_x100=30, settle_ms=200)
    link.call("source_led", level=80)
    shutdowns = link.subscribe("shutdown")
    link.start_plan(t_arm + 100_000)
    link.call("sim_clock_hold", hold=0)
    assert shutdowns.get(timeout=30).fields["reason"] == 1
    last_beat = t_arm + 30 * 100_000
    ev = events(trace)
    sd = [int(e[0]) for e in ev if e[1] == "SHUTDOWN"]
    assert len(sd) == 1
    assert last_beat + HB_TIMEOUT_US < sd[0] <= last_beat + HB_TIMEOUT_US + PUMP_PERIOD_US
    at = [e for e in ev if int(e[0]) == sd[0]]
    kinds = {e[1]: e[2:] for e in at}
    assert kinds["PUMP"] == ["0"] and kinds["VALVE"] == ["1"] and kinds["SRC"] == ["0"]
    levels, trig = {}, 0
    for e in ev:
        if int(e[0]) > sd[0]:
            break
        if e[1] == "LED":
            levels[int(e[2])] = int(e[3])
        elif e[1] == "TRIG":
            trig = int(e[2], 16) if e[3] == "1" else 0
    assert levels and not any(levels.values()) and trig == 0
    # Nothing lights or pumps after it.
    after = [e for e in ev if int(e[0]) > sd[0]]
    assert not any(e[1] == "LED" and e[3] != "0" for e in after)
    assert not any(e[1] == "PUMP" and e[2] != "0" for e in after)
