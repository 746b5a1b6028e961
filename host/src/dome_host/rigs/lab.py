"""The ``lab`` rig provider: the hardware a lab's rig config names, opened and identified.

Registered in the ``dome.rigs`` entry-point group as ``lab``; every command
that takes ``--sim`` takes ``--rig-config FILE``, which selects it with that
file (:mod:`dome_host.rigs.lab_config` reads it).  ``provide({"config": path})``
opens, in this order, each step undone if a later one fails:

1. the controller link (serial, USB HID or CAN), ``identify`` (a schema hash
   that differs from this host's is refused, saying which side to update),
   the clock mapping, the heartbeat;
2. the interlock lines, when the file has ``[interlocks]``;
3. every dome camera, line-triggered or behind
   :class:`~dome_host.devices.software_trigger.SoftwareTriggeredCamera`, each
   refusing exposures outside its configured limits;
4. the fiber head (the controller's pump and source LED) and its camera.

The handle carries what :mod:`dome_host.rigs.providers` lists, plus
``trigger_latency_us`` (the plan's LED window extension for software
triggers), ``led_geometry`` (the geometry file's checked positions, a
:class:`~dome_host.rigs.led_geometry.LedGeometry`, read before any device is
opened; None: the calibration's lights.json) and ``config``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time

from dome_host.devices.camera import CameraInfo, FrameStatus, TriggerInfo, TriggerMode
from dome_host.devices.discovery import open_cameras
from dome_host.devices.software_trigger import SoftwareTriggeredCamera
from dome_host.errors import CameraError, HardwareError, UsageError
from dome_host.mcu.link import McuLink
from dome_host.mcu.sensor_head import McuSensorHead
from dome_host.rigs.led_geometry import LedGeometry
from dome_host.rigs.lab_config import ControllerConfig, LabCamera, LabRigConfig, load_lab_config

OPTIONS = ("config",)
FRAME_GRACE_S = 2.0      # readout and transfer after a fiber exposure ends
# A USB CDC controller re-enumerates within about a second after reset; a
# pty's other end (qemu) notices a new reader within a second.
IDENTIFY_PATIENCE_S = 3.0


def identify(link: McuLink, patience_s: float = IDENTIFY_PATIENCE_S):
    """``link.identify()``, asked again for ``patience_s``: a controller that has just booted (after
    a flash or a power cycle) or a link that was just opened may miss the first ones."""
    deadline = time.monotonic() + patience_s
    while True:
        try:
            return link.identify()
        except HardwareError:
            if time.monotonic() >= deadline:
                raise


def open_link(cfg: ControllerConfig) -> McuLink:
    """The controller link the config names (not yet identified)."""
    if cfg.link == "serial":
        return McuLink.open_serial(cfg.device, cfg.baud)
    if cfg.link == "hid":
        return McuLink.open_hid(cfg.vendor_id, cfg.product_id)
    return McuLink.open_can(cfg.can_interface, cfg.can_channel, bitrate=cfg.can_bitrate_bps)


class LimitedCamera:
    """A camera that refuses, at arm, exposures outside the lab's limits for it."""

    def __init__(self, camera, lab: LabCamera):
        self.camera, self.lab = camera, lab
        self.name = lab.name

    def __getattr__(self, attr):
        return getattr(self.camera, attr)

    @property
    def info(self) -> CameraInfo:
        return self.camera.info

    def get_frame(self, timeout_s: float):
        """The next frame, as (H, W, C): backends give a mono or Bayer frame as (H, W)."""
        frame = self.camera.get_frame(timeout_s)
        if frame is not None and getattr(frame.data, "ndim", 0) == 2:
            frame.data = frame.data[:, :, None]
        return frame

    def arm(self, trigger: TriggerInfo) -> None:
        outside = [e for e in trigger.exposure_us if not self.lab.exposure_min_us <= e <= self.lab.exposure_max_us]
        if outside:
            raise CameraError(f"camera {self.name}: exposure {outside[0]} us is outside its limits "
                              f"{self.lab.exposure_min_us}..{self.lab.exposure_max_us} us (rig config)",
                              hint="choose exposures within the camera's limits, or correct the limits "
                                   "in the rig config")
        if self.lab.trigger == "line" and trigger.mode == TriggerMode.SOFTWARE:
            raise CameraError(f"camera {self.name} is line-triggered in the rig config")
        self.camera.arm(trigger)


class FiberCamera:
    """The fiber head's camera as ``fiber_sensor`` wants it: ``capture(exposure_s, temperature_c)``."""

    def __init__(self, camera):
        self.camera = camera

    def capture(self, exposure_s: float, temperature_c: float):
        exposure_us = max(1, int(round(exposure_s * 1e6)))
        self.camera.arm(TriggerInfo(number_of_events=1, mode=TriggerMode.SOFTWARE, exposure_us=(exposure_us,)))
        try:
            self.camera.software_trigger()
            frame = self.camera.get_frame(timeout_s=exposure_s + FRAME_GRACE_S)
        finally:
            self.camera.disarm()
        if frame is None:
            raise CameraError(f"the fiber camera gave no frame for a {exposure_s:.4g} s exposure",
                              hint="check its cable; dome rig check probes it")
        if frame.status != FrameStatus.OK:
            raise CameraError(f"the fiber camera's frame came back {frame.status.value}",
                              hint="check its cable and the camera network's packet loss")
        data = frame.data
        return data[:, :, 0] if data.ndim == 3 and data.shape[2] == 1 else data

    def close(self) -> None:
        self.camera.close()


@dataclasses.dataclass
class LabRigHandle:
    config: LabRigConfig
    link: McuLink
    identity: object
    cameras: dict
    trigger_lines: dict
    led_channels: tuple
    trigger_latency_us: int
    led_geometry: LedGeometry | None
    interlocks: object | None = None
    sensor_head: McuSensorHead | None = None
    fiber_camera: FiberCamera | None = None


def open_camera(lab: LabCamera, link: McuLink, latency_budget_us: int):
    """One configured camera behind the Camera protocol, as the rig triggers it."""
    camera = LimitedCamera(open_cameras({lab.name: lab.entry})[lab.name], lab)
    if lab.trigger == "software":
        return SoftwareTriggeredCamera(camera, link, lab.entry.trigger_line, latency_budget_us)
    return camera


def open_interlocks(cfg):
    from dome_host.devices.interlocks import InterlockConfig, Interlocks

    return Interlocks(InterlockConfig(chip_path=cfg.chip, estop_line=cfg.estop_offset, door_line=cfg.door_offset,
                                      trigger_monitor_line=cfg.trigger_monitor_offset,
                                      debounce_us=cfg.debounce_us, active_low=cfg.active_level == "low"))


@contextlib.contextmanager
def open_lab_rig(cfg: LabRigConfig):
    """The rig handle; everything opened is closed again on the way out, whatever happened."""
    geometry = cfg.led_geometry()        # a wrong file is refused before any device is opened
    with contextlib.ExitStack() as stack:
        link = stack.enter_context(open_link(cfg.controller))
        identity = identify(link)
        link.clock.sync(link)
        link.start_heartbeat(cfg.controller.heartbeat_period_ms / 1000)
        interlocks = None
        if cfg.interlocks is not None:
            interlocks = open_interlocks(cfg.interlocks)
            stack.callback(interlocks.close)
            interlocks.start()           # edges reach the capture's InterlockGuard from its thread
        cameras = {}
        for name, lab in cfg.cameras.items():
            cameras[name] = open_camera(lab, link, cfg.trigger_latency_us)
            stack.callback(cameras[name].close)
        head = fiber_camera = None
        if cfg.fiber is not None:
            f = cfg.fiber
            head = McuSensorHead(link, setpoint_kpa=f.setpoint_kpa, tolerance_kpa=f.tolerance_kpa,
                                 settle_ms=f.settle_ms, source_level=f.source_level)
            fiber_camera = FiberCamera(LimitedCamera(open_cameras({"fiber": f.camera.entry})["fiber"], f.camera))
            stack.callback(fiber_camera.close)
        yield LabRigHandle(config=cfg, link=link, identity=identity, cameras=cameras,
                           trigger_lines={n: c.entry.trigger_line for n, c in cfg.cameras.items()},
                           led_channels=cfg.leds.channels, trigger_latency_us=cfg.trigger_latency_us,
                           led_geometry=geometry, interlocks=interlocks, sensor_head=head,
                           fiber_camera=fiber_camera)


def provide(options: dict):
    """The ``lab`` entry point: ``options["config"]`` is the rig config file."""
    unknown = sorted(set(options) - set(OPTIONS))
    if unknown:
        raise UsageError(f"the lab rig takes no option {unknown[0]!r}",
                         hint="the lab rig is described by its config file: --rig-config FILE")
    if "config" not in options:
        raise UsageError("the lab rig needs its config file", hint="give --rig-config FILE")
    return open_lab_rig(load_lab_config(options["config"]))
