"""Rig providers over the simulators, for the host's tests (and the shape of dome_sim's ``sim`` rig).

``sim_rig`` starts the native firmware and simulated cameras, as
``SimulatedDome`` does; ``attached_rig`` joins a firmware that is already
running (its link and pin trace), which is how a daemon restarted after
SIGKILL meets the same controller again.  Tests name them as
``--rig test_session_cli_rigs:sim_rig`` with this folder on ``PYTHONPATH``.
"""

from __future__ import annotations

import contextlib
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from dome_host.mcu.link import McuLink
from dome_sim.camera import SimCamera
from dome_sim.dome import SimulatedDome
from dome_sim.render.radiance import RadianceCache
from dome_sim.render.scenes import FluorilonTarget, SphereSubject
from dome_sim.rig import demo_rig
from dome_sim.trace import TraceFollower

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

SCENES = {"sphere": SphereSubject, "fluorilon": FluorilonTarget}


class SimHandle:
    """A SimulatedDome seen through the rig-handle interface (led_channels, vacuum_kpa)."""

    def __init__(self, dome, rig):
        self.dome, self.rig = dome, rig
        self.link, self.identity, self.cameras = dome.link, dome.identity, dome.cameras
        self.trigger_lines = dome.trigger_lines
        self.led_channels = tuple(led.channel for led in rig.leds)
        self._t0 = time.monotonic()

    def vacuum_kpa(self) -> float:
        """A steady suction near 5 kPa with a slow ripple (a stand-in trace for the dashboard)."""
        return 5.0 + 0.2 * math.sin(time.monotonic() - self._t0)


def _rig(options: dict):
    return demo_rig(int(options.get("n_leds", 6)), int(options.get("n_cameras", 3)),
                    int(options.get("size_px", 16)), int(options.get("seed", 7)))


@contextlib.contextmanager
def sim_rig(options: dict):
    """Options: n_leds, n_cameras, size_px, seed, scene, noise, faults ({camera|"*": {...}}), workdir."""
    rig = _rig(options)
    scene = SCENES[options.get("scene", "sphere")]()
    with contextlib.ExitStack() as stack:
        workdir = options.get("workdir") or stack.enter_context(tempfile.TemporaryDirectory())
        dome = stack.enter_context(SimulatedDome(rig, scene, Path(workdir), noise=bool(options.get("noise", True)),
                                                 camera_faults=options.get("faults")))
        yield SimHandle(dome, rig)


class AttachedHandle:
    def __init__(self, link, cameras, rig):
        self.link, self.cameras, self.rig = link, cameras, rig
        self.identity = link.identity
        self.trigger_lines = {spec.name: spec.trigger_line for spec in rig.cameras}
        self.led_channels = tuple(led.channel for led in rig.leds)


@contextlib.contextmanager
def attached_rig(options: dict):
    """Join a running native firmware: options ``link`` and ``trace`` paths, plus the rig's own."""
    rig = _rig(options)
    trace = Path(options["trace"])
    follower = TraceFollower(str(trace))
    cache = RadianceCache(SCENES[options.get("scene", "sphere")](), rig)
    rng = np.random.default_rng(rig.seed)
    cameras = {}
    for spec in rig.cameras:
        cam = SimCamera(spec, cache, np.random.default_rng(rng.integers(1 << 63)),
                        noise=bool(options.get("noise", True)), **(options.get("faults") or {}).get("*", {}))
        follower.listen(spec.trigger_line, cam.on_exposure)
        cameras[spec.name] = cam
    # The trace holds the earlier host's exposures: read past them before any camera is armed.
    backlog = sum(1 for line in trace.read_text().splitlines() if line and not line.startswith("#"))
    follower.start()
    deadline = time.monotonic() + 10.0
    while follower.lines_read < backlog and time.monotonic() < deadline:
        time.sleep(0.01)
    link = McuLink.open_serial(str(options["link"]))
    try:
        link.identify()
        link.clock.sync(link)
        link.start_heartbeat()
        yield AttachedHandle(link, cameras, rig)
    finally:
        link.close()
        follower.stop()


def test_the_sim_rig_provides_what_a_capture_needs(tmp_path):
    with sim_rig({"n_leds": 3, "n_cameras": 2, "workdir": str(tmp_path)}) as handle:
        assert set(handle.cameras) == {"cam00", "cam01"}
        assert handle.trigger_lines == {"cam00": 0, "cam01": 1}
        assert handle.led_channels == (0, 1, 2)
        assert handle.link.status()["heartbeat_armed"] == 1
        assert 4.0 < handle.vacuum_kpa() < 6.0


@pytest.mark.parametrize("spec", ["test_session_cli_rigs:sim_rig"])
def test_a_dotted_path_names_a_provider(spec):
    from dome_host.rigs.providers import load_provider
    assert load_provider(spec).__name__ == "sim_rig"
