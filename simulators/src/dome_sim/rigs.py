"""The simulated rig as a rig provider: what ``dome capture run --sim`` and ``dome fiber measure --sim`` use.

Registered in the ``dome.rigs`` entry-point group as ``sim``, so the host
finds it without importing the simulators.  ``provide(options)`` returns a
context manager giving a handle with the attributes the host's rig
interface names (``dome_host.rigs.providers``): ``link``, ``identity``,
``cameras``, ``trigger_lines``, ``led_channels``, ``vacuum_kpa``, ``interlocks``
(the door and e-stop chain), and for the
fiber measurement ``sensor_head`` (the firmware's pump and source LED behind
the controller link), ``fiber_camera`` and ``fiber_truth``.

Options: ``n_leds``, ``n_cameras``, ``size_px``, ``seed``, ``scene``
(``sphere`` or ``fluorilon``), ``noise``, ``faults`` ({camera or "*":
{drop_fraction, corrupt_fraction}}), ``workdir``, ``paper`` (the 150-LED,
16-camera geodesic dome), ``fiber_seed``, ``fiber_photons``,
``fiber_time_scale``, ``fiber_leak_at_capture``.
"""

from __future__ import annotations

import contextlib
import json
import tempfile
from pathlib import Path

import numpy as np

from dome_host.errors import UsageError
from dome_host.mcu.sensor_head import McuSensorHead
from dome_sim.dome import SimulatedDome
from dome_sim.interlocks import SimInterlocks
from dome_sim.render.scenes import FluorilonTarget, SphereSubject
from dome_sim.rig import demo_rig
from dome_sim.sensor_head.coupled import FirmwareCoupledFiberCamera
from dome_sim.sensor_head.head import SensorHeadSim
from dome_sim.sensor_head.media import TABLE1, SkinMedia, nominal_media

SCENES = {"sphere": SphereSubject, "fluorilon": FluorilonTarget}


class SimRigHandle:
    def __init__(self, dome: SimulatedDome, rig, scene, options: dict):
        self.dome, self.rig = dome, rig
        self.link, self.identity, self.cameras = dome.link, dome.identity, dome.cameras
        self.trigger_lines = dome.trigger_lines
        self.led_channels = tuple(led.channel for led in rig.leds)
        self.scene = scene
        self.interlocks = SimInterlocks()
        self.sensor_head = McuSensorHead(dome.link)
        self._fiber_seed = int(options.get("fiber_seed", 0))
        self._fiber_photons = int(options.get("fiber_photons", 200_000))
        self.fiber_sim = SensorHeadSim(rng=self._fiber_seed, n_photons=self._fiber_photons)
        self.fiber_camera = FirmwareCoupledFiberCamera(
            self.fiber_sim, self.sensor_head, time_scale=float(options.get("fiber_time_scale", 0.02)),
            leak_at_capture=options.get("fiber_leak_at_capture"))

    def place_fiber_head(self, site: str) -> SkinMedia:
        """Put the same head (same fibers, throughput, placement errors) on another site's skin.

        The site's sigma_tr is drawn around the paper's Table 1 mean for that site
        ("chin" is Table 1's "neck, below the chin"); the spread is a tenth of the
        table's variance, in line with Fig. 11's extremes.
        """
        key = {"chin": "neck"}.get(site, site)
        mean, var = (np.asarray(v, float) for v in TABLE1[key])
        rng = np.random.default_rng([self._fiber_seed, sum(map(ord, key))])
        sigma_tr = mean * np.exp(np.sqrt(0.1 * var) / mean * rng.standard_normal(mean.size))
        media = nominal_media(sigma_tr_mm=sigma_tr)
        self.fiber_sim = SensorHeadSim(media=media, rng=self._fiber_seed, n_photons=self._fiber_photons)
        self.fiber_camera.sim = self.fiber_sim
        return media

    def vacuum_kpa(self) -> float:
        """The suction the firmware's pump loop measures, kPa."""
        return self.sensor_head.status().vacuum_kpa

    def set_scene(self, scene_name: str) -> None:
        self.scene = SCENES[scene_name]()
        self.dome.set_scene(self.scene)

    def write_truth(self, folder: Path) -> Path:
        """``truth/ground_truth.json``: the scene and the rig as rendered (docs/data-formats.md)."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=False)
        path = folder / "ground_truth.json"
        path.write_text(json.dumps({"subject": self.scene.truth(), "rig": self.rig.truth_json()},
                                   indent=2, default=float))
        return path

    def write_fiber_factory_calibration(self, path: Path) -> Path:
        """The sensor head's fiber layout and throughput as delivered with the head."""
        self.fiber_sim.write_calibration(path)
        return Path(path)


def _rig(options: dict):
    if options.get("paper"):
        from dome_sim.geodesic import paper_rig
        return paper_rig(int(options.get("seed", 7)), size_px=int(options.get("size_px", 64)))
    return demo_rig(int(options.get("n_leds", 24)), int(options.get("n_cameras", 3)),
                    int(options.get("size_px", 160)), int(options.get("seed", 7)))


OPTIONS = frozenset({"n_leds", "n_cameras", "size_px", "seed", "scene", "noise", "faults", "workdir", "paper",
                     "fiber_seed", "fiber_photons", "fiber_time_scale", "fiber_leak_at_capture"})


@contextlib.contextmanager
def provide(options: dict):
    unknown = sorted(set(options) - OPTIONS)
    if unknown:
        raise UsageError(f"the sim rig has no option {', '.join(map(repr, unknown))}; nothing was started",
                         hint=f"its options are {', '.join(sorted(OPTIONS))}")
    rig = _rig(options)
    scene = SCENES[options.get("scene", "sphere")]()
    with contextlib.ExitStack() as stack:
        workdir = options.get("workdir") or stack.enter_context(tempfile.TemporaryDirectory())
        dome = stack.enter_context(SimulatedDome(rig, scene, Path(workdir),
                                                 noise=bool(options.get("noise", True)),
                                                 camera_faults=options.get("faults")))
        yield SimRigHandle(dome, rig, scene, options)
