"""The lab's hardware rig, declared in one typed, strict TOML file.

The file names every part the host talks to: the controller link (serial,
USB HID or CAN), each dome camera (its backend, how it is found, its trigger:
the controller's trigger line wired to its input, or a software trigger),
the gpiod interlock lines, the LED channels and where their geometry comes
from (the daily calibration's, or a file of surveyed positions on the
``dome_radius_mm`` sphere, read by :mod:`dome_host.rigs.led_geometry`), and
the fiber sensor head with its camera.  The commented template is
in docs/hardware-backends.md.

Strict: a key that is not known is an error naming the key and its table;
a wrong type, a value out of range, a missing key, a trigger line or
address used twice are errors naming the table, before any device is
touched.  Units are in the names (``baud``, ``exposure_min_us``).

A rig triggers all its dome cameras one way: by line, or by software.  A
software trigger comes late by the camera's latency, so the controller keeps
each step's LED lit for the exposure plus the rig's latency budget (the
largest ``trigger_latency_us``); a line-triggered camera exposing for the
trigger's width would take that longer exposure too.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

from dome_host.devices.discovery import CameraEntry, parse_camera_config
from dome_host.errors import UsageError
from dome_host.protocol.dictionary import CONSTANTS

LINKS = ("serial", "hid", "can")
TRIGGERS = ("line", "software")
ACTIVE_LEVELS = ("low", "high")
# A software trigger's budget: above this the LED on-time cap leaves no exposure.
MAX_TRIGGER_LATENCY_US = CONSTANTS["max_led_on_us"] // 2
# The fiber camera exposes under the head's continuous source LED, not a dome flash.
MAX_FIBER_EXPOSURE_US = 60_000_000


@dataclass(frozen=True)
class ControllerConfig:
    link: str                           # serial | hid | can
    device: str = ""                    # serial: /dev/ttyACM0
    baud: int = 1_000_000
    vendor_id: int = CONSTANTS["usb_vid"]
    product_id: int = CONSTANTS["usb_pid"]
    can_interface: str = "socketcan"    # python-can interface: socketcan, slcan, ...
    can_channel: str = ""
    can_bitrate_bps: int = 500_000
    heartbeat_period_ms: int = 200


@dataclass(frozen=True)
class LabCamera:
    """One camera: the backend's own entry, and how the lab triggers and limits it."""

    entry: CameraEntry
    trigger: str                        # line | software
    exposure_min_us: int
    exposure_max_us: int
    trigger_latency_us: int = 0         # software: host trigger to exposure start, at most

    @property
    def name(self) -> str:
        return self.entry.name


@dataclass(frozen=True)
class InterlockLines:
    chip: str
    estop_offset: int
    door_offset: int
    active_level: str = "low"           # the level that reads as SAFE (closed contact)
    trigger_monitor_offset: int | None = None
    debounce_us: int = 5_000


@dataclass(frozen=True)
class LedConfig:
    channels: tuple[int, ...]
    geometry: str                       # "calibration" (lights.json) or a geometry file
    dome_radius_mm: float | None = None  # a geometry file's LEDs lie on this sphere ...
    radius_tolerance_mm: float = 10.0    # ... within this


@dataclass(frozen=True)
class FiberConfig:
    camera: LabCamera
    setpoint_kpa: float = 5.0
    tolerance_kpa: float = 0.3
    settle_ms: int = 500
    source_level: int = 255


@dataclass(frozen=True)
class LabRigConfig:
    path: Path
    name: str
    controller: ControllerConfig
    cameras: dict[str, LabCamera]
    leds: LedConfig
    interlocks: InterlockLines | None = None
    fiber: FiberConfig | None = None

    @property
    def software_triggered(self) -> bool:
        return any(c.trigger == "software" for c in self.cameras.values())

    @property
    def trigger_latency_us(self) -> int:
        """How much longer than its exposure each step keeps its LED lit."""
        return max((c.trigger_latency_us for c in self.cameras.values()), default=0)

    def led_geometry(self):
        """The geometry file's checked LED positions (:mod:`dome_host.rigs.led_geometry`), or None
        when the LED directions come from the daily calibration; UsageError when the file is wrong."""
        from dome_host.rigs.led_geometry import read_led_geometry

        path = self.geometry_path()
        if path is None:
            return None
        return read_led_geometry(path, self.leds.channels, self.leds.dome_radius_mm,
                                 self.leds.radius_tolerance_mm)

    def geometry_path(self) -> Path | None:
        if self.leds.geometry == "calibration":
            return None
        path = Path(self.leds.geometry)
        return path if path.is_absolute() else self.path.parent / path


class _Table:
    """Reads one TOML table: every key checked, every read key marked, the rest refused."""

    def __init__(self, source: Path, where: str, raw):
        self.source, self.where = source, where
        if not isinstance(raw, Mapping):
            raise self.error(f"is not a table (found {type(raw).__name__})")
        self.raw = dict(raw)
        self._seen: set[str] = set()

    def error(self, message: str, hint: str = "") -> UsageError:
        return UsageError(f"rig config {self.source}: [{self.where}] {message}",
                          hint=hint or "fix the rig config file; no device was opened")

    def get(self, key: str, kind: type, default=..., lo=None, hi=None, choices=None):
        self._seen.add(key)
        if key not in self.raw:
            if default is ...:
                raise self.error(f"missing {key}")
            return default
        value = self.raw[key]
        ok = isinstance(value, kind) and not (kind in (int, float) and isinstance(value, bool))
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value, ok = float(value), True
        if not ok:
            raise self.error(f"{key} = {value!r} is not a {kind.__name__}")
        if choices is not None and value not in choices:
            raise self.error(f"{key} = {value!r} is not one of {', '.join(map(str, choices))}")
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise self.error(f"{key} = {value} is outside {lo}..{hi}")
        return value

    def sub(self, key: str, required: bool = True):
        self._seen.add(key)
        if key not in self.raw:
            if required:
                raise self.error(f"missing table [{self.where}.{key}]" if self.where else f"missing [{key}]")
            return None
        return _Table(self.source, f"{self.where}.{key}" if self.where else key, self.raw[key])

    def done(self, allowed_extra: tuple[str, ...] = ()) -> None:
        unknown = [k for k in self.raw if k not in self._seen and k not in allowed_extra]
        if unknown:
            known = sorted(self._seen | set(allowed_extra))
            raise self.error(f"unknown key {unknown[0]!r}", hint=f"[{self.where or 'top level'}] takes: "
                             f"{', '.join(known)}; fix the rig config file")


def _controller(t: _Table) -> ControllerConfig:
    link = t.get("link", str, choices=LINKS)
    period = t.get("heartbeat_period_ms", int, 200, lo=20, hi=CONSTANTS["heartbeat_timeout_ms"] // 2)
    if link == "serial":
        cfg = ControllerConfig(link, device=t.get("device", str), baud=t.get("baud", int, 1_000_000, lo=9600),
                               heartbeat_period_ms=period)
    elif link == "hid":
        cfg = ControllerConfig(link, vendor_id=t.get("vendor_id", int, CONSTANTS["usb_vid"], lo=0, hi=0xFFFF),
                               product_id=t.get("product_id", int, CONSTANTS["usb_pid"], lo=0, hi=0xFFFF),
                               heartbeat_period_ms=period)
    else:
        cfg = ControllerConfig(link, can_interface=t.get("can_interface", str, "socketcan"),
                               can_channel=t.get("can_channel", str),
                               can_bitrate_bps=t.get("can_bitrate_bps", int, 500_000, lo=10_000, hi=1_000_000),
                               heartbeat_period_ms=period)
    t.done()
    return cfg


_LAB_CAMERA_KEYS = ("trigger", "exposure_min_us", "exposure_max_us", "trigger_latency_us")


def _camera(t: _Table, name: str, trigger_line: int | None, max_exposure_us: int) -> LabCamera:
    trigger = t.get("trigger", str, choices=TRIGGERS)
    lo_us = t.get("exposure_min_us", int, lo=1)
    hi_us = t.get("exposure_max_us", int, lo=1, hi=max_exposure_us)
    if lo_us > hi_us:
        raise t.error(f"exposure_min_us {lo_us} is above exposure_max_us {hi_us}")
    if trigger == "software":
        latency = t.get("trigger_latency_us", int, lo=1, hi=MAX_TRIGGER_LATENCY_US)
    elif "trigger_latency_us" in t.raw:
        raise t.error("trigger_latency_us is only for trigger = \"software\"")
    else:
        latency = 0
    backend_keys = {k: v for k, v in t.raw.items() if k not in _LAB_CAMERA_KEYS}
    if trigger_line is not None:
        backend_keys.setdefault("trigger_line", trigger_line)
    try:
        entry = parse_camera_config({name: backend_keys})[name]
    except UsageError as exc:
        raise t.error(exc.message.split("]: ", 1)[-1], exc.hint) from exc
    return LabCamera(entry, trigger, lo_us, hi_us, latency)


def _interlocks(t: _Table) -> InterlockLines:
    cfg = InterlockLines(chip=t.get("chip", str), estop_offset=t.get("estop_offset", int, lo=0),
                         door_offset=t.get("door_offset", int, lo=0),
                         active_level=t.get("active_level", str, "low", choices=ACTIVE_LEVELS),
                         trigger_monitor_offset=t.get("trigger_monitor_offset", int, None, lo=0),
                         debounce_us=t.get("debounce_us", int, 5_000, lo=0, hi=100_000))
    offsets = [o for o in (cfg.estop_offset, cfg.door_offset, cfg.trigger_monitor_offset) if o is not None]
    if len(set(offsets)) != len(offsets):
        raise t.error(f"estop_offset, door_offset and trigger_monitor_offset must differ (got {offsets})")
    t.done()
    return cfg


def _leds(t: _Table, n_leds: int) -> LedConfig:
    t._seen.add("channels")
    channels = t.raw.get("channels")
    if not isinstance(channels, list) or not channels or not all(
            isinstance(c, int) and not isinstance(c, bool) for c in channels):
        raise t.error(f"channels = {channels!r} is not a list of LED channel numbers")
    bad = [c for c in channels if not 0 <= c < n_leds]
    if bad:
        raise t.error(f"LED channel {bad[0]} is outside 0..{n_leds - 1}")
    if len(set(channels)) != len(channels):
        raise t.error("an LED channel is listed twice")
    geometry = t.get("geometry", str)
    if geometry == "calibration":
        radius, tolerance = t.get("dome_radius_mm", float, None, lo=1.0, hi=10_000.0), 10.0
    else:
        radius = t.get("dome_radius_mm", float, lo=1.0, hi=10_000.0)
        tolerance = t.get("radius_tolerance_mm", float, 10.0, lo=0.1, hi=radius / 2)
    cfg = LedConfig(tuple(channels), geometry=geometry, dome_radius_mm=radius, radius_tolerance_mm=tolerance)
    t.done()
    return cfg


def _fiber(t: _Table, dome: dict[str, LabCamera]) -> FiberConfig:
    cam_table = t.sub("camera")
    camera = _camera(cam_table, "fiber", 0, MAX_FIBER_EXPOSURE_US)
    if camera.trigger != "software":
        raise cam_table.error("the fiber camera is triggered by the host: trigger = \"software\"")
    for other in dome.values():
        for key in ("address", "serial", "device", "camera_num"):
            value = camera.entry.option(key)
            if value is not None and other.entry.backend == camera.entry.backend \
                    and other.entry.option(key) == value:
                raise cam_table.error(f"{key} {value!r} is also given to camera {other.name}")
    cfg = FiberConfig(camera, setpoint_kpa=t.get("setpoint_kpa", float, 5.0, lo=0.01,
                                                 hi=CONSTANTS["max_setpoint_kpa_x100"] / 100),
                      tolerance_kpa=t.get("tolerance_kpa", float, 0.3, lo=0.01,
                                          hi=CONSTANTS["max_tolerance_kpa_x100"] / 100),
                      settle_ms=t.get("settle_ms", int, 500, lo=0, hi=CONSTANTS["max_settle_ms"]),
                      source_level=t.get("source_level", int, 255, lo=1, hi=255))
    if cfg.tolerance_kpa >= cfg.setpoint_kpa:
        raise t.error(f"tolerance_kpa {cfg.tolerance_kpa} must be below setpoint_kpa {cfg.setpoint_kpa}")
    t.done()
    return cfg


def parse_lab_config(raw: Mapping, source: Path) -> LabRigConfig:
    """Check a parsed TOML document and return the typed rig; UsageError names what is wrong."""
    top = _Table(source, "", raw)
    name = top.get("name", str)
    controller = _controller(top.sub("controller"))
    cams_table = top.sub("cameras")
    if not cams_table.raw:
        raise cams_table.error("names no camera", hint="give one [cameras.NAME] table per camera")
    cameras = {}
    for cam_name in cams_table.raw:
        cameras[cam_name] = _camera(cams_table.sub(cam_name), cam_name, None, CONSTANTS["max_led_on_us"])
    try:
        parse_camera_config({n: dict(c.entry.options, backend=c.entry.backend,
                                     trigger_line=c.entry.trigger_line) for n, c in cameras.items()})
    except UsageError as exc:
        raise cams_table.error(exc.message.split("camera config ", 1)[-1], exc.hint) from exc
    triggers = {c.trigger for c in cameras.values()}
    if len(triggers) > 1:
        raise cams_table.error("mixes trigger = \"line\" and \"software\" cameras",
                               hint="a rig triggers all its dome cameras one way: the plan's LED windows "
                                    "differ for the two; give every camera the same trigger")
    leds = _leds(top.sub("leds"), CONSTANTS["n_leds"])
    interlocks_t = top.sub("interlocks", required=False)
    interlocks = _interlocks(interlocks_t) if interlocks_t else None
    fiber_t = top.sub("fiber", required=False)
    fiber = _fiber(fiber_t, cameras) if fiber_t else None
    top.done()
    cfg = LabRigConfig(source, name, controller, cameras, leds, interlocks, fiber)
    longest = CONSTANTS["max_led_on_us"] - cfg.trigger_latency_us
    too_long = [c.name for c in cameras.values() if c.exposure_max_us > longest]
    if too_long:
        raise cams_table.error(f"camera {too_long[0]}: exposure_max_us plus the rig's trigger latency budget "
                               f"{cfg.trigger_latency_us} us exceeds the firmware's LED on-time cap "
                               f"{CONSTANTS['max_led_on_us']} us", hint=f"lower exposure_max_us to {longest}")
    return cfg


def load_lab_config(path: Path | str) -> LabRigConfig:
    """Read and check a rig config file."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
    except OSError as exc:
        raise UsageError(f"cannot read the rig config {path}: {exc.strerror or exc}",
                         hint="give --rig-config the path of the lab's rig file "
                              "(template in docs/hardware-backends.md)") from exc
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"rig config {path} is not valid TOML: {exc}",
                         hint="fix the syntax; no device was opened") from exc
    return parse_lab_config(raw, path)
