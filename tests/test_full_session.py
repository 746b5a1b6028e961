"""A whole session at the paper's counts: 2 exposures x 150 LEDs x 16 cameras = 4,800 frames.

The native firmware runs the sequence over its pty; 16 simulated cameras on
16 trigger lines render what the firmware's pin trace says was lit, at 16 x 16
pixels to keep the test fast; 1 % of frames are dropped on the wire.  Every
frame must land in the store exactly once, matched to the right step: the
test re-renders each stored frame from its ledger line (LED, trigger ticks)
with the noise-free camera model and demands the same counts, and checks
first that the rendering tells every LED apart, so a frame stored under the
wrong step could not pass.
"""

from __future__ import annotations

import datetime as dt
import time

import numpy as np
import pytest
import zarr

from dome_host.catalog import Catalog
from dome_host.session.job import CaptureJob, CaptureRequest
from dome_host.session.validate import validate_session
from dome_host.store.session_store import read_ledger
from dome_sim.dome import SimulatedDome
from dome_sim.render.scenes import SphereSubject
from dome_sim.rig import demo_rig

pytestmark = pytest.mark.slow

N_LEDS, N_CAMERAS, SIZE_PX = 150, 16, 16
EXPOSURES_US = (3_000, 12_000)
# 50 ms slots (20 fps): inside the firmware's caps (30 Hz flash rate, 25 ms between LED
# on-edges) with 25 ms of slack, since the native firmware fires a late step late and a
# loaded two-core test machine can delay it; 300 slots take 15 s a pass.
PERIOD_US = 50_000


class Handle:
    def __init__(self, dome, rig):
        self.link, self.identity, self.cameras = dome.link, dome.identity, dome.cameras
        self.trigger_lines = dome.trigger_lines
        self.led_channels = tuple(led.channel for led in rig.leds)


def test_every_one_of_4800_frames_lands_once_and_matched(tmp_path):
    rig = demo_rig(N_LEDS, N_CAMERAS, SIZE_PX)
    store = tmp_path / "store"
    Catalog(store).add_calibration("cal", dt.datetime.now(dt.timezone.utc).isoformat(), 24.0, "calibration/x")
    t0 = time.monotonic()
    with SimulatedDome(rig, SphereSubject(), tmp_path / "rig", noise=False,
                       camera_faults={"*": {"drop_fraction": 0.01}}) as dome:
        job = CaptureJob(store, CaptureRequest(subject="S0150", exposures_us=EXPOSURES_US,
                                               frame_period_us=PERIOD_US, max_repair_passes=3))
        summary = job.run(Handle(dome, rig))
        wall_s = time.monotonic() - t0
        assert summary["status"] == "complete", summary
        assert summary["frames"] == 2 * N_LEDS * N_CAMERAS == 4800
        assert summary["repaired"] > 0            # the 1 % drops happened and were re-shot

        session = store / summary["session"].split(str(store) + "/")[1]
        report = validate_session(session)
        assert report["ok"] and report["stored"] == 4800, report["problems"]
        ok = [e for e in read_ledger(session) if e["status"] == "ok"]
        assert len(ok) == len({(e["camera"], e["step"]) for e in ok}) == 4800

        raw = zarr.open_group(str(session / "raw.zarr"), mode="r")
        for name, cam in dome.cameras.items():
            # The rendering encodes the LED: all 150 noise-free images of a camera differ.
            first = {cam.expose(((led, EXPOSURES_US[0] / 1e6),)).tobytes() for led in range(N_LEDS)}
            assert len(first) == N_LEDS, f"{name} cannot tell its LEDs apart"
            frames = raw[name][:]
            for e in (e for e in ok if e["camera"] == name):
                led = e["step"] % N_LEDS              # two_pass: every LED at exposure 0, then at 1
                assert e["led"] == led and e["exposure_us"] == EXPOSURES_US[e["step"] // N_LEDS]
                dose_s = (e["mcu_end_tick"] - e["mcu_start_tick"]) / 1e6
                expected = cam.expose(((led, dose_s),))
                assert np.array_equal(frames[e["step"]], expected), (name, e["step"])
    assert wall_s < 120, f"the session took {wall_s:.0f} s"
