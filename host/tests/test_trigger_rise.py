"""The firmware's trigger_rise report, against the real native firmware and its pin trace.

A software-triggered rig fires its cameras on this message, so it must come
for every step, name the step and its trigger mask, carry the tick the
trigger pins really rose (the pin trace's and the frame_report's
``start_tick``), come after the step's LED went on and before the step's
frame_report.
"""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess

import pytest

from dome_host.mcu import McuLink, PlanStep

FIRMWARE = pathlib.Path(os.environ.get("FACEDOME_FIRMWARE", "build/firmware/native/facedome-fw"))
pytestmark = pytest.mark.skipif(not FIRMWARE.is_file(),
                                reason=f"native firmware not built at {FIRMWARE} (make firmware)")


def test_every_step_reports_its_rise_between_led_on_and_frame_report(tmp_path):
    trace = tmp_path / "pins.trace"
    proc = subprocess.Popen([str(FIRMWARE), "--link", str(tmp_path / "mcu.link"), "--trace", str(trace)],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().startswith("link: /dev/pts/")
        with McuLink.open_serial(str(tmp_path / "mcu.link")) as link:
            link.identify()
            link.clock.sync(link, n=16)
            steps = [PlanStep(led=3 + k, level=200, settle_us=2_000, exposure_us=4_000 + 1_000 * k,
                              period_us=40_000, trigger_mask=0b101 if k % 2 else 0b011) for k in range(4)]
            link.upload_plan(steps)
            rises, reports = link.subscribe("trigger_rise"), link.subscribe("frame_report")
            done = link.subscribe("plan_done")
            link.start_heartbeat(0.1)
            link.start_plan(link.clock.now_tick() + 100_000)
            got_rises = [rises.get(timeout=2.0) for _ in steps]
            got_reports = [reports.get(timeout=2.0) for _ in steps]
            done.get(timeout=1.0)
            link.stop_heartbeat()
            assert rises.empty()
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=5) == 0
    pins = [ln.split() for ln in trace.read_text().splitlines()[1:]]
    trig_up = [int(t) for t, kind, _, edge in (p for p in pins if p[1] == "TRIG") if edge == "1"]
    led_on = [int(p[0]) for p in pins if p[1] == "LED" and p[3] != "0"]
    for k, (rise, rep, step) in enumerate(zip(got_rises, got_reports, steps)):
        assert rise.fields == {"step": k, "trigger_mask": step.trigger_mask, "tick": rep.fields["start_tick"]}
        assert rise.fields["tick"] == trig_up[k] and led_on[k] <= rise.fields["tick"]
        assert rise.host_time <= rep.host_time
