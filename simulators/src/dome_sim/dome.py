"""The simulated rig, assembled: native controller, trace-following cameras, a scene.

Seen from the host, this is hardware: the controller speaks the real protocol
over a real pseudo-terminal (pyserial), the cameras implement the host's
camera protocol and are triggered by the controller's own pin changes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dome_host.mcu.link import McuLink
from dome_sim.camera import SimCamera
from dome_sim.controller import ControllerProcess, start_controller
from dome_sim.render.radiance import RadianceCache
from dome_sim.sensor import SensorModel
from dome_sim.rig import Rig
from dome_sim.trace import TraceFollower


class SimulatedDome:
    """Context manager: ``with SimulatedDome(rig, scene, workdir) as dome: dome.link, dome.cameras``."""

    def __init__(self, rig: Rig, scene, workdir: Path, noise: bool = True,
                 camera_faults: dict[str, dict] | None = None,
                 controller_args: tuple[str, ...] = (), sensor_effects: dict | None = None):
        """``camera_faults`` maps a camera name, or ``"*"`` for all, to SimCamera fault
        settings (``drop_fraction``, ``corrupt_fraction``)."""
        self.rig, self.workdir = rig, Path(workdir)
        self.noise = noise
        self.camera_faults = camera_faults or {}
        # None: the linear sensor; a dict of SensorModel effects (bayer, demosaic, noise,
        # vignetting, nonlinear) gives every camera the richer sensor of dome_sim.sensor
        self.sensor_effects = sensor_effects
        self.controller_args = controller_args
        self._scene = scene
        self.controller: ControllerProcess | None = None
        self.link: McuLink | None = None
        self.follower: TraceFollower | None = None
        self.cameras: dict[str, SimCamera] = {}
        self.identity = None

    def __enter__(self) -> "SimulatedDome":
        self.controller = start_controller(self.workdir, self.controller_args)
        try:
            self.follower = TraceFollower(str(self.controller.trace_path))
            self.follower.start()
            cache = RadianceCache(self._scene, self.rig)
            rng = np.random.default_rng(self.rig.seed)
            for spec in self.rig.cameras:
                faults = {**self.camera_faults.get("*", {}), **self.camera_faults.get(spec.name, {})}
                sensor = None
                if self.sensor_effects is not None:
                    sensor = SensorModel.from_camera(spec, seed=self.rig.seed, **self.sensor_effects)
                cam = SimCamera(spec, cache, np.random.default_rng(rng.integers(1 << 63)),
                                noise=self.noise, sensor=sensor, **faults)
                self.follower.listen(spec.trigger_line, cam.on_exposure)
                self.cameras[spec.name] = cam
            self.link = McuLink.open_serial(str(self.controller.link_path))
            self.identity = self.link.identify()
            self.link.clock.sync(self.link)
            self.link.start_heartbeat()
        except BaseException:
            self.close()
            raise
        return self

    @property
    def trigger_lines(self) -> dict[str, int]:
        return {spec.name: spec.trigger_line for spec in self.rig.cameras}

    def set_scene(self, scene) -> None:
        """Put another object at the head position (a calibration target, a subject)."""
        self._scene = scene
        cache = RadianceCache(scene, self.rig)
        for cam in self.cameras.values():
            cam.radiance = cache

    def close(self) -> None:
        if self.link is not None:
            self.link.close()
            self.link = None
        if self.follower is not None:
            self.follower.stop()
        if self.controller is not None:
            self.controller.stop()

    def __exit__(self, *exc) -> None:
        self.close()
