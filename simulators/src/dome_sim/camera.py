"""A simulated camera that implements the host's camera protocol.

It is wired, like a real camera, to one trigger line of the controller: it
exposes for as long as the line is high (trigger-width mode) and integrates
whatever LEDs the controller actually lit during that time.  The sensor model
is linear with shot and read noise, a black level, 12-bit output and
saturation.  Faults can be injected (dropped or corrupted frames) for the
host's repair tests.

A moving scene (the head, :mod:`dome_sim.render.face_scene`) is rendered at
each plan step's own time: :meth:`SimCamera.set_schedule` gives the step
times, the arm's ``TriggerInfo.steps`` says which step each trigger is, and
the signal kept per (LED, time) is the one a trigger integrates.
"""

from __future__ import annotations

import queue
import threading

import numpy as np

from dome_host.devices.camera import CameraInfo, Frame, FrameStatus, TriggerInfo
from dome_sim.render.radiance import RadianceCache
from dome_sim.rig import CameraSpec
from dome_sim.trace import Exposure


class SimCamera:
    def __init__(self, spec: CameraSpec, radiance: RadianceCache, rng: np.random.Generator,
                 noise: bool = True, drop_fraction: float = 0.0, corrupt_fraction: float = 0.0,
                 sensor=None):
        """``sensor``: a :class:`dome_sim.sensor.SensorModel` for the richer sensor (response
        curve, Bayer mosaic, vignetting, crosstalk, dark current); None keeps the linear one."""
        self.spec, self.rng, self.noise = spec, rng, noise
        self.sensor = sensor
        self.set_radiance(radiance)
        self._vignette = sensor.vignetting_map() if sensor is not None and sensor.vignetting else None
        self.drop_fraction, self.corrupt_fraction = drop_fraction, corrupt_fraction
        self._frames: queue.Queue = queue.Queue()
        self._armed = False
        self._frame_id = 0
        self._lock = threading.Lock()
        self.exposures_seen = 0
        self._step_times: dict[int, float] = {}
        self._event_steps: tuple[int, ...] = ()

    def set_radiance(self, radiance: RadianceCache) -> None:
        """Look at another scene; signals kept for the previous one are dropped."""
        self.radiance = radiance
        self._signals: dict[tuple[int, float | None], np.ndarray] = {}

    def set_schedule(self, step_times_s: dict[int, float]) -> None:
        """The subject's time (s) at each plan step, for a moving scene; empty for a still one."""
        self._step_times = dict(step_times_s)

    def prepare(self, channel: int, t_s: float | None = None) -> None:
        """Keep the noise-free signal rate of LED ``channel`` at subject time ``t_s`` (float32, the
        sensor's front end), so that a frame under it costs only the noise, response, ADC (and
        demosaic) of :meth:`expose`."""
        key = (int(channel), t_s)
        self._signals[key] = self._signal_rate(*key).astype(np.float32)

    def signal_bytes(self) -> int:
        """Memory (bytes) that :meth:`prepare` keeps per LED."""
        s = self.spec
        return 4 * s.width * s.height * (1 if self.sensor is not None and self.sensor.bayer else 3)

    def _signal_rate(self, channel: int, t_s: float | None = None) -> np.ndarray:
        kept = self._signals.get((channel, t_s))
        if kept is not None:
            return kept
        image = (self.radiance.image(self.spec, channel) if t_s is None
                 else self.radiance.image(self.spec, channel, t_s))
        if self.sensor is not None:
            return self.sensor.signal_rate(image, self._vignette)
        return image * self.spec.gain

    @property
    def info(self) -> CameraInfo:
        s = self.spec
        mosaic = self.sensor is not None and self.sensor.bayer and not self.sensor.demosaic
        return CameraInfo(serial=s.name, width=s.width, height=s.height, channels=1 if mosaic else 3,
                          bit_depth=s.bit_depth, black_level=s.black_level, saturation=s.saturation)

    def arm(self, trigger: TriggerInfo) -> None:
        with self._lock:
            self._frames = queue.Queue()
            self._frame_id = 0
            self._event_steps = tuple(trigger.steps)
            self._armed = True

    def disarm(self) -> None:
        with self._lock:
            self._armed = False

    def close(self) -> None:
        self.disarm()

    def get_frame(self, timeout_s: float) -> Frame | None:
        try:
            return self._frames.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def on_exposure(self, exp: Exposure) -> None:
        """Called by the trace follower at the falling edge of this camera's trigger."""
        with self._lock:
            if not self._armed:
                return
            fid = self._frame_id
            self._frame_id += 1
        self.exposures_seen += 1
        if self.drop_fraction and self.rng.random() < self.drop_fraction:
            return                                  # the frame is lost on the wire
        step = self._event_steps[fid] if fid < len(self._event_steps) else None
        data = self.expose(exp.doses, (exp.end_tick - exp.start_tick) * 1e-6, self._step_times.get(step))
        status = FrameStatus.OK
        if self.corrupt_fraction and self.rng.random() < self.corrupt_fraction:
            data = data[: data.shape[0] // 2]       # a truncated transfer
            status = FrameStatus.INCOMPLETE
        self._frames.put(Frame(camera=self.spec.name, frame_id=fid,
                               device_tick=exp.start_tick + self.spec.device_tick_offset,
                               exposure_us=exp.end_tick - exp.start_tick, data=data, status=status))

    def expose(self, doses, exposure_s: float | None = None, t_s: float | None = None) -> np.ndarray:
        """Raw counts uint16 for the given LED doses (channel, seconds at full level), of the scene
        at subject time ``t_s`` (None: a still scene).

        (H, W, 3) with the linear sensor or a demosaicing one, (H, W) for a raw Bayer mosaic.
        """
        s = self.spec
        signal = None
        for channel, dose_s in doses:                     # linear counts above black, per colour site
            part = self._signal_rate(int(channel), t_s) * dose_s
            signal = part if signal is None else signal + part
        if signal is None:
            signal = np.zeros((s.height, s.width) if self.sensor is not None and self.sensor.bayer
                              else (s.height, s.width, 3))
        if self.sensor is not None:
            width_s = exposure_s if exposure_s and exposure_s > 0 else max(sum(d for _, d in doses), 1e-6)
            return self.sensor.expose_signal(signal, width_s, self.rng if self.sensor.noise else None)
        if self.noise:
            electrons = self.rng.poisson(signal * s.electrons_per_count)
            signal = electrons / s.electrons_per_count
            signal = signal + self.rng.normal(0.0, s.read_noise_counts, signal.shape)
        counts = np.rint(signal + s.black_level)
        return np.clip(counts, 0, s.saturation).astype(np.uint16)
