"""Probe every device a lab rig config names: one verdict each, with what to do.

``dome rig check --config lab.toml`` runs :func:`check_rig_config`.  Unlike
opening the rig (all or nothing), every probe runs even when an earlier one
failed, so the technician sees all that is wrong at once: the file itself,
the controller link, its schema hash against this host's, the clock mapping,
the interlock lines, each camera (and for a software-triggered one, that a
software trigger gives a frame), the LED channels and geometry, the fiber
head and its camera.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass

from dome_host.devices.camera import TriggerInfo, TriggerMode
from dome_host.devices.discovery import open_cameras
from dome_host.errors import DomeError, ProtocolMismatch
from dome_host.mcu.link import shutdown_text
from dome_host.protocol.dictionary import PUMP_STATES, SCHEMA_HASH, STATES
from dome_host.rigs.lab import identify, open_camera, open_interlocks, open_link
from dome_host.rigs.lab_config import LabRigConfig, load_lab_config

MAX_CLOCK_RMS_US = 200.0
PROBE_FRAME_TIMEOUT_S = 3.0
FLASH_HINT = ("flash the firmware built from this checkout: make firmware, then "
              "dome firmware flash (docs/hardware-backends.md), and run dome rig check again")


@dataclass(frozen=True)
class Check:
    name: str
    ok: bool
    detail: str
    hint: str = ""

    def line(self) -> str:
        text = f"{'ok ' if self.ok else 'NO '} {self.name:<16} {self.detail}"
        return text + (f"\n     what to do: {self.hint}" if not self.ok and self.hint else "")

    def to_json(self) -> dict:
        return {"check": self.name, "ok": self.ok, "detail": self.detail, "hint": "" if self.ok else self.hint}


def _failed(name: str, err: DomeError) -> Check:
    return Check(name, False, err.message, err.hint)


def controller_checks(cfg: LabRigConfig, stack: contextlib.ExitStack):
    """Checks of the link, dictionary, safety state and clock; the open link or None."""
    c = cfg.controller
    where = {"serial": c.device, "hid": f"USB {c.vendor_id:04x}:{c.product_id:04x}",
             "can": f"{c.can_interface}:{c.can_channel}"}[c.link]
    try:
        link = stack.enter_context(open_link(c))
    except DomeError as err:
        return [Check("controller", False, f"{c.link} link {where}: {err.message}",
                      f"check the cable and power, and [controller] in {cfg.path}"
                      + (" (ls /dev/ttyACM* /dev/ttyUSB* lists serial ports)" if c.link == "serial" else ""))], None
    try:
        ident = identify(link)
    except ProtocolMismatch as err:
        return [Check("controller", True, f"{c.link} link {where} answers"),
                Check("schema hash", False, err.message, FLASH_HINT)], None
    except DomeError as err:
        return [_failed("controller", err)], None
    out = [Check("controller", True, f"{c.link} link {where}: protocol v{ident.protocol_version}, "
                 f"{ident.n_leds} LEDs, reset cause {ident.reset_cause}"),
           Check("schema hash", True, f"{ident.schema_hash:08x}, as this host's {SCHEMA_HASH:08x}")]
    status = link.status()
    latched = STATES.get(status["state"]) == "shutdown"
    out.append(Check("safety", not latched,
                     shutdown_text(status["shutdown_reason"]) if latched else "no shutdown latched",
                     "fix the cause; a capture clears a lapsed-heartbeat shutdown itself"))
    quality = link.clock.sync(link)
    out.append(Check("clock", quality["rms_us"] <= MAX_CLOCK_RMS_US,
                     f"rms {quality['rms_us']:.1f} us, round trip {quality['rtt_us']:.0f} us",
                     "the host is loaded or the link is noisy"))
    return out, link


def interlock_checks(cfg: LabRigConfig, stack: contextlib.ExitStack) -> list[Check]:
    if cfg.interlocks is None:
        return [Check("interlocks", True, "none configured (the controller's e-stop input still works)")]
    from dome_host.devices.interlocks import describe_interlocks
    try:
        lines = open_interlocks(cfg.interlocks)
    except DomeError as err:
        return [_failed("interlocks", err)]
    stack.callback(lines.close)
    state = lines.state()
    return [Check("interlocks", state.safe, f"{cfg.interlocks.chip}: {describe_interlocks(state)}",
                  "close the door and release the e-stop; if they are, check the wiring and active_level")]


def _probe_software_trigger(cam, lab) -> Check:
    inner = cam.camera
    exposure_us = lab.exposure_min_us
    inner.arm(TriggerInfo(number_of_events=1, mode=TriggerMode.SOFTWARE, exposure_us=(exposure_us,)))
    try:
        t0 = time.monotonic()
        inner.software_trigger()
        frame = inner.get_frame(PROBE_FRAME_TIMEOUT_S)
        took_ms = (time.monotonic() - t0) * 1e3
    finally:
        inner.disarm()
    if frame is None:
        return Check(f"camera {lab.name}", False, f"no frame {PROBE_FRAME_TIMEOUT_S:.0f} s after a software trigger",
                     "check the camera's trigger mode support and its network's packet size")
    return Check(f"camera {lab.name} trigger", frame.status.value == "ok",
                 f"a software trigger's frame came back {frame.status.value} in {took_ms:.0f} ms "
                 f"(trigger to exposure start may take {lab.trigger_latency_us / 1e3:.0f} ms)",
                 "check the camera network for packet loss")


def camera_checks(cfg: LabRigConfig, link, stack: contextlib.ExitStack) -> list[Check]:
    out = []
    for name, lab in cfg.cameras.items():
        where = lab.entry.option("address") or lab.entry.option("device") or lab.entry.option("serial") \
            or f"#{lab.entry.option('camera_num')}"
        try:
            cam = open_camera(lab, link, cfg.trigger_latency_us)
        except DomeError as err:
            out.append(Check(f"camera {name}", False, f"{lab.entry.backend} {where}: {err.message}",
                             err.hint or f"check its power and cable, and [cameras.{name}] in {cfg.path}"))
            continue
        stack.callback(cam.close)
        info = cam.info
        out.append(Check(f"camera {name}", True, f"{lab.entry.backend} {where}: {info.serial}, "
                         f"{info.width}x{info.height}x{info.channels} {info.bit_depth}-bit, trigger "
                         + (f"line {lab.entry.trigger_line}" if lab.trigger == "line" else "software")))
        if lab.trigger == "software":
            try:
                out.append(_probe_software_trigger(cam, lab))
            except DomeError as err:
                out.append(_failed(f"camera {name} trigger", err))
    return out


def led_checks(cfg: LabRigConfig, link) -> list[Check]:
    n_leds = link.identity.n_leds if link is not None and link.identity else None
    out = []
    if n_leds is not None:
        beyond = [ch for ch in cfg.leds.channels if ch >= n_leds]
        out.append(Check("leds", not beyond, f"{len(cfg.leds.channels)} channels"
                         + (f"; channel {beyond[0]} is beyond the controller's {n_leds}" if beyond else ""),
                         "fix [leds] channels"))
    try:
        geometry = cfg.led_geometry()
    except DomeError as err:
        out.append(_failed("led geometry", err))
        return out
    if geometry is None:
        out.append(Check("led geometry", True, "from the daily calibration's lights.json"))
    else:
        out.append(Check("led geometry", True, geometry.describe()))
    return out


def fiber_checks(cfg: LabRigConfig, link, stack: contextlib.ExitStack) -> list[Check]:
    if cfg.fiber is None:
        return []
    out = []
    if link is not None:
        try:
            pump = link.call("pump_status")
            out.append(Check("fiber head", True, f"pump {PUMP_STATES.get(pump['state'], pump['state'])}, vent "
                             f"{'open' if pump['vent_open'] else 'closed'}"))
        except DomeError as err:
            out.append(_failed("fiber head", err))
    lab = cfg.fiber.camera
    try:
        cam = open_cameras({"fiber": lab.entry})["fiber"]
        stack.callback(cam.close)
        info = cam.info
        out.append(Check("fiber camera", True, f"{info.serial}, {info.width}x{info.height} {info.bit_depth}-bit"))
    except DomeError as err:
        out.append(Check("fiber camera", False, err.message, err.hint or f"check [fiber.camera] in {cfg.path}"))
    return out


def check_rig_config(path) -> tuple[list[Check], LabRigConfig | None]:
    """Every check of the rig at ``path``; the config is None when the file itself is wrong."""
    try:
        cfg = load_lab_config(path)
    except DomeError as err:
        return [Check("config", False, err.message, err.hint)], None
    out = [Check("config", True, f"{cfg.path}: {cfg.name!r}, {len(cfg.cameras)} cameras, "
                 f"{len(cfg.leds.channels)} LEDs, trigger "
                 + (f"software (budget {cfg.trigger_latency_us} us)" if cfg.software_triggered else "line"))]
    with contextlib.ExitStack() as stack:
        checks, link = controller_checks(cfg, stack)
        out += checks
        out += interlock_checks(cfg, stack)
        out += camera_checks(cfg, link, stack)
        out += led_checks(cfg, link)
        out += fiber_checks(cfg, link, stack)
    return out, cfg
