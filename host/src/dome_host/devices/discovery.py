"""Open the dome's cameras from a typed, strict configuration.

The configuration is a mapping of camera name to entry, as read from TOML
or JSON::

    [cameras.cam00]
    backend = "aravis"            # aravis | v4l2 | libcamera
    address = "192.168.10.100"    # GigE: opened directly, never by broadcast
    serial = "DOME00"             # checked against what the camera reports
    trigger_line = 0              # the controller's trigger output wired to it (0..15)
    trigger_source = "Line0"      # the camera's input that output drives
    pixel_format = "Mono16"

Every key is checked: a key the backend does not know, a wrong type, a
value out of range, a trigger line or address used twice are all errors
that name the camera and the key, before any camera is touched.  Opening is
all-or-nothing: if one camera fails, the ones already open are closed.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Mapping

from dome_host.devices.camera import Camera
from dome_host.errors import DomeError, UsageError
from dome_host.protocol.dictionary import CONSTANTS

N_TRIGGER_LINES = CONSTANTS["n_triggers"]
BACKENDS = ("aravis", "v4l2", "libcamera")

# key -> (type, backends that accept it)
_KEYS: dict[str, tuple[type, tuple[str, ...]]] = {
    "backend": (str, BACKENDS),
    "trigger_line": (int, BACKENDS),
    "address": (str, ("aravis",)),
    "interface_address": (str, ("aravis",)),
    "serial": (str, ("aravis",)),
    "trigger_source": (str, ("aravis",)),
    "pixel_format": (str, ("aravis", "v4l2")),
    "roi_px": (list, ("aravis",)),
    "packet_size_bytes": (int, ("aravis",)),
    "device": (str, ("v4l2",)),
    "width_px": (int, ("v4l2", "libcamera")),
    "height_px": (int, ("v4l2", "libcamera")),
    "exposure_control": (str, ("v4l2",)),
    "exposure_unit_us": (float, ("v4l2",)),
    "trigger_control": (str, ("v4l2",)),
    "trigger_source_control": (str, ("v4l2",)),
    "trigger_source_value": (int, ("v4l2",)),
    "camera_num": (int, ("libcamera",)),
    "raw_format": (str, ("libcamera",)),
    "trigger_param_path": (str, ("libcamera",)),
    "trigger_exposure": (str, ("libcamera",)),
    "black_level": (int, ("v4l2", "libcamera")),
}
_REQUIRED = {"aravis": (), "v4l2": ("device", "width_px", "height_px"),
             "libcamera": ("camera_num", "width_px", "height_px")}


@dataclass(frozen=True)
class CameraEntry:
    """One camera's configuration, checked."""

    name: str
    backend: str
    trigger_line: int
    options: tuple[tuple[str, object], ...] = ()     # the backend's own keys, in config order

    def option(self, key: str, default=None):
        return dict(self.options).get(key, default)


def _bad(name: str, message: str, hint: str = "") -> UsageError:
    return UsageError(f"camera config [{name}]: {message}",
                      hint=hint or "fix the camera configuration file; nothing was opened")


def parse_camera_config(config: Mapping) -> dict[str, CameraEntry]:
    """Check a name -> entry mapping and return the typed entries."""
    if not isinstance(config, Mapping) or not config:
        raise UsageError("the camera configuration is empty or not a table of cameras",
                         hint="give one [cameras.NAME] table per camera")
    entries: dict[str, CameraEntry] = {}
    for name, raw in config.items():
        if not isinstance(raw, Mapping):
            raise _bad(name, "is not a table of keys")
        backend = raw.get("backend")
        if backend not in BACKENDS:
            raise _bad(name, f"backend {backend!r} is not one of {', '.join(BACKENDS)}")
        for key, value in raw.items():
            if key not in _KEYS or backend not in _KEYS[key][1]:
                allowed = sorted(k for k, (_, b) in _KEYS.items() if backend in b)
                raise _bad(name, f"unknown key {key!r} for backend {backend}",
                           hint=f"{backend} cameras take: {', '.join(allowed)}")
            kind = _KEYS[key][0]
            ok = isinstance(value, kind) and not (kind is int and isinstance(value, bool))
            if kind is float and isinstance(value, int) and not isinstance(value, bool):
                ok = True
            if not ok:
                raise _bad(name, f"{key} = {value!r} is not a {kind.__name__}")
        missing = [k for k in ("trigger_line", *_REQUIRED[backend]) if k not in raw]
        if backend == "aravis" and "address" not in raw and "serial" not in raw:
            missing.append("address or serial")
        if missing:
            raise _bad(name, f"missing {', '.join(missing)}")
        line = raw["trigger_line"]
        if not 0 <= line < N_TRIGGER_LINES:
            raise _bad(name, f"trigger_line {line} is outside 0..{N_TRIGGER_LINES - 1}")
        roi = raw.get("roi_px")
        if roi is not None and (len(roi) != 4 or not all(isinstance(v, int) and v >= 0 for v in roi)):
            raise _bad(name, f"roi_px = {roi!r} is not [x, y, width, height] in pixels")
        for key in ("width_px", "height_px", "packet_size_bytes"):
            if key in raw and raw[key] <= 0:
                raise _bad(name, f"{key} = {raw[key]} must be positive")
        options = tuple((k, v) for k, v in raw.items() if k not in ("backend", "trigger_line"))
        entries[str(name)] = CameraEntry(str(name), backend, line, options)
    _check_unique(entries)
    return entries


def _check_unique(entries: dict[str, CameraEntry]) -> None:
    """A trigger line drives one camera; a camera is opened by one entry."""
    seen: dict = {}
    for e in entries.values():
        claims = [("trigger_line", e.trigger_line)]
        claims += [(key, (e.backend, e.option(key))) for key in ("address", "serial", "device", "camera_num")
                   if e.option(key) is not None]
        for key, value in claims:
            if (key, value) in seen:
                shown = value[1] if isinstance(value, tuple) else value
                raise _bad(e.name, f"{key} {shown!r} is also given to camera {seen[(key, value)]}")
            seen[(key, value)] = e.name


def _open_one(entry: CameraEntry) -> Camera:
    opt = dict(entry.options)
    if entry.backend == "aravis":
        from dome_host.devices.aravis import AravisCamera, AravisSettings
        roi = opt.get("roi_px")
        settings = AravisSettings(**_pick(AravisSettings, opt, roi_px=tuple(roi) if roi else None))
        return AravisCamera.open(entry.name, address=opt.get("address"), serial=opt.get("serial"),
                                 interface_address=opt.get("interface_address"), settings=settings)
    if entry.backend == "v4l2":
        from dome_host.devices.v4l2 import V4L2Camera, V4L2Settings
        return V4L2Camera(entry.name, opt["device"], V4L2Settings(**_pick(V4L2Settings, opt)))
    from dome_host.devices.libcamera import LibcameraCamera, LibcameraSettings
    return LibcameraCamera(entry.name, opt["camera_num"], LibcameraSettings(**_pick(LibcameraSettings, opt)))


def _pick(cls, opt: dict, **override) -> dict:
    names = {f.name for f in fields(cls)}
    picked = {k: v for k, v in opt.items() if k in names}
    picked.update({k: v for k, v in override.items() if k in names})
    return picked


def trigger_lines(entries: Mapping[str, CameraEntry]) -> dict[str, int]:
    """Camera name -> the controller trigger line wired to it (what a rig handle reports)."""
    return {name: e.trigger_line for name, e in entries.items()}


def open_cameras(config: Mapping) -> dict[str, Camera]:
    """Open every configured camera, or none: the first failure closes those already open."""
    entries = config if config and all(isinstance(v, CameraEntry) for v in config.values()) \
        else parse_camera_config(config)
    opened: dict[str, Camera] = {}
    try:
        for name, entry in entries.items():
            opened[name] = _open_one(entry)
    except DomeError:
        for cam in opened.values():
            cam.close()
        raise
    return opened
