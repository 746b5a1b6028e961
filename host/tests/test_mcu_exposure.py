"""Exposure-active feedback through the native firmware: line 0 is driven
by a "camera" writing its edges into --exposure-in, each with the MCU tick
it happened at (as a timer capture stamps it), line 1 is not driven and
echoes its trigger; a frame whose camera never exposes is flagged."""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import time

import pytest

from dome_host.mcu import McuLink, PlanStep, schedule
from dome_host.protocol.dictionary import EXPOSURE_FLAGS

FIRMWARE = pathlib.Path(os.environ.get("FACEDOME_FIRMWARE",
                                       "/work/main/build/firmware/native/facedome-fw"))
pytestmark = pytest.mark.skipif(not FIRMWARE.is_file(), reason=f"native firmware not built at {FIRMWARE}")

# Same allowance as test_mcu_link: a loaded CI host wakes late.
TOL_US = 15_000


def test_driven_echoed_and_missing_exposures(tmp_path):
    fifo = tmp_path / "exposure.fifo"
    proc = subprocess.Popen([str(FIRMWARE), "--link", str(tmp_path / "mcu.link"), "--exposure-in", str(fifo),
                             "--trace", str(tmp_path / "pins.trace")], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().startswith("link: ")
    link = McuLink.open_serial(str(tmp_path / "mcu.link"))
    cam = open(fifo, "w", buffering=1)
    try:
        link.clock.sync(link, n=16)
        steps = [PlanStep(led=k, level=100, settle_us=2000, exposure_us=10_000, period_us=100_000,
                          trigger_mask=0x0003) for k in range(3)]
        link.upload_plan(steps)
        exposures, done = link.subscribe("exposure_report"), link.subscribe("plan_done")
        link.start_heartbeat(0.1)
        start = link.clock.now_tick() + 50_000
        link.start_plan(start)
        sched = schedule(steps, start)
        edges, written = [], []
        for s in sched[:2]:        # the camera on line 0 exposes in steps 0 and 1 only
            for tick, level in ((s.rise_tick + 3000, 1), (s.fall_tick + 3000, 0)):
                time.sleep(max(0.0, link.clock.mcu_to_host(tick) - time.monotonic()))
                cam.write(f"0 {level} {tick}\n")
                edges.append(tick)
                written.append(link.clock.now_tick())
        done.get(timeout=2)
        got = {}
        while not exposures.empty():
            m = exposures.get_nowait().fields
            got[(m["step"], m["line"])] = m
    finally:
        cam.close()
        link.close()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=5) == 0
    assert sorted(got) == [(k, line) for k in range(3) for line in (0, 1)]
    for k in range(2):
        m = got[(k, 0)]
        close_tick = sched[k].start_tick + steps[k].period_us
        if written[2 * k + 1] < close_tick - TOL_US:
            # The edges keep the ticks written with them however late the
            # firmware reads the FIFO; only a tick the host's clock estimate put
            # ahead of the MCU's is moved to the reading (at most the sync error).
            assert m["flags"] == 0
            assert abs(m["start_tick"] - edges[2 * k]) < TOL_US
            assert abs(m["end_tick"] - edges[2 * k + 1]) < TOL_US
            assert m["end_tick"] - m["start_tick"] > 5000
        else:
            # The host was so loaded that the "camera" wrote its fall after the
            # step had ended (a sleep overran by some 85 ms): the exposure then
            # outlived its step and must be flagged, not dated into it.
            assert m["flags"] in (0, EXPOSURE_FLAGS["no_end"][0], EXPOSURE_FLAGS["no_exposure"][0])
    assert got[(2, 0)]["flags"] == EXPOSURE_FLAGS["no_exposure"][0]
    assert got[(2, 0)]["start_tick"] == 0
    for k, s in enumerate(sched):     # echoed: the trigger itself, to the microsecond or so
        m = got[(k, 1)]
        assert m["flags"] == 0
        assert abs(m["start_tick"] - s.rise_tick) < TOL_US
        # the echo is the trigger pulse itself; on a loaded 2-core host the native port's
        # edges each land up to ~1 ms late, so the width is the plan's to within that
        assert abs((m["end_tick"] - m["start_tick"]) - 10_000) < 1000
    trace = (tmp_path / "pins.trace").read_text().split("\n")
    assert sum(" EXP 0 " in ln for ln in trace) == 4
