"""The simulated rig, assembled: native controller, trace-following cameras, a scene.

Seen from the host, this is hardware: the controller speaks the real protocol
over a real pseudo-terminal (pyserial), the cameras implement the host's
camera protocol and are triggered by the controller's own pin changes.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from dome_host.mcu.link import McuLink
from dome_sim.camera import SimCamera
from dome_sim.controller import ControllerProcess, start_controller
from dome_sim.render.radiance import radiance_source
from dome_sim.sensor import SensorModel
from dome_sim.rig import Rig
from dome_sim.trace import TraceFollower


MEMORY_BUDGET_BYTES = 4 * 1024**3      # what a capture may keep of noise-free signals (float32)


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
            cache = radiance_source(self._scene, self.rig)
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
        cache = radiance_source(scene, self.rig)
        for cam in self.cameras.values():
            cam.set_radiance(cache)

    def prepare_capture(self, steps, period_s: float, progress=None) -> int:
        """Render the scene under the plan's ``steps`` ((index, LED) pairs) for every camera now and
        keep each as its sensor's noise-free signal (when that fits :data:`MEMORY_BUDGET_BYTES`);
        returns the shortest trigger period (us) at which the cameras keep up.

        A moving scene (``scene.moves``) is rendered at each step's time, ``index x period_s``
        (the period the plan asked for, not the longer one the cameras may need), and the
        cameras are told which time each step is; a still scene once per LED.
        LEDs are the outer loop, so each LED's shadow map and subsurface blur serve all 16
        cameras.  A real camera makes a frame in its trigger slot; a simulated one spends CPU on
        it (the sensor's noise, response and ADC, and the render too when nothing could be kept).
        All cameras share one trace-follower thread, so a slot must hold ``n_cameras`` frames;
        twice the measured cost leaves room for a loaded machine.
        """
        moves = bool(getattr(self._scene, "moves", False))
        times = {int(i): int(i) * float(period_s) if moves else None for i, _ in steps}
        if moves:
            self._scene.step_times_s = dict(times)
        keys = sorted({(int(led), times[int(i)]) for i, led in steps},
                      key=lambda k: (k[0], -1.0 if k[1] is None else k[1]))
        cams = list(self.cameras.values())
        for cam in cams:
            cam.set_schedule({i: t for i, t in times.items() if t is not None})
        if sum(c.signal_bytes() for c in cams) * len(keys) <= MEMORY_BUDGET_BYTES:
            for k, key in enumerate(keys):
                for cam in cams:
                    cam.prepare(*key)
                if progress is not None:
                    progress(k + 1, len(keys))
        doses, t_first = ((keys[0][0], 1e-3),), keys[0][1]
        cams[0].expose(doses, 1e-3, t_first)         # warm; an LED not kept is rendered in each
        t0 = time.perf_counter()
        for _ in range(3):
            cams[0].expose(doses, 1e-3, t_first)
        per_frame_s = (time.perf_counter() - t0) / 3
        return int(2.0e6 * per_frame_s * len(cams))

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
