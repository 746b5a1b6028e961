"""Is this dome fit to capture?  The checks behind ``dome doctor``, each a verdict and what to do.

The controller link and its command dictionary (schema hash against this
host's), its state (a latched shutdown and why), the clock mapping's
quality, every camera (it answers and says what frames it gives), the
store's free disk space against a session's size, and the calibration's age
against its validity window.  :func:`run_checks` runs them all;
:func:`verdict_code` is the exit code a NO-GO gives (that of the first
failed check, so a script can tell a cable from a full disk).
"""

from __future__ import annotations

import contextlib
import shutil
from pathlib import Path

from dome_host.catalog import Catalog
from dome_host.errors import (EXIT_CAMERA, EXIT_DATA, EXIT_HARDWARE, EXIT_PROTOCOL, EXIT_SAFETY, EXIT_STORE,
                              DomeError, HardwareError, ProtocolMismatch, UsageError)
from dome_host.mcu.link import McuLink, shutdown_text
from dome_host.protocol.dictionary import SCHEMA_HASH
from dome_host.protocol.states import ControllerState
from dome_host.rigs.providers import open_rig

# A session: 300 frames per camera; at the paper's 1300 x 1030 x 16 bit, ~0.8 GB a camera.
SESSIONS_OF_MARGIN = 3
MAX_CLOCK_RMS_US = 200.0
PAPER_FRAME_BYTES = 16 * 1300 * 1030 * 2
PAPER_STEPS = 300
CHECK_CODES = {"controller": EXIT_HARDWARE, "rig": EXIT_HARDWARE, "clock": EXIT_HARDWARE,
               "dictionary": EXIT_PROTOCOL, "safety": EXIT_SAFETY, "cameras": EXIT_CAMERA,
               "disk": EXIT_STORE, "calibration": EXIT_DATA}


def _check(name: str, ok: bool, detail: str, hint: str = "") -> dict:
    return {"check": name, "ok": bool(ok), "detail": detail, "hint": "" if ok else hint}


def controller_checks(link) -> list[dict]:
    out = []
    try:
        ident = link.identity or link.identify()
    except DomeError as err:
        return [_check("controller", False, err.message, err.hint + (
            "; dome firmware flash writes this host's image over USB DFU"
            if isinstance(err, ProtocolMismatch) else ""))]
    out.append(_check("controller", True, f"protocol v{ident.protocol_version}, reset cause {ident.reset_cause}"))
    out.append(_check("dictionary", ident.schema_hash == SCHEMA_HASH,
                      f"schema {ident.schema_hash:08x} (host {SCHEMA_HASH:08x})", "make firmware, then dome firmware flash"))
    status = link.status()
    latched = status["state"] == ControllerState.SHUTDOWN
    out.append(_check("safety", not latched,
                      shutdown_text(status["shutdown_reason"]) if latched else "no shutdown latched",
                      "fix the cause; a capture or resume clears a lapsed-heartbeat shutdown itself"))
    quality = link.clock.quality if link.clock.synced else link.clock.sync(link)
    out.append(_check("clock", quality["rms_us"] <= MAX_CLOCK_RMS_US,
                      f"rms {quality['rms_us']:.1f} us, round trip {quality['rtt_us']:.0f} us, "
                      f"drift {quality['drift_ppm']:.1f} ppm", "the host is loaded or the link is noisy"))
    return out


def camera_checks(cameras: dict) -> tuple[list[dict], int]:
    out, frame_bytes = [], 0
    for name, cam in sorted(cameras.items()):
        try:
            info = cam.info
        except Exception as exc:          # any backend failure is this check's verdict
            out.append(_check(f"camera {name}", False, f"does not answer: {exc}", "check its cable"))
            continue
        frame_bytes += info.width * info.height * info.channels * 2
        out.append(_check(f"camera {name}", True, f"{info.serial}: {info.width}x{info.height}x"
                          f"{info.channels}, {info.bit_depth}-bit"))
    return out, frame_bytes


def _existing_parent(path: Path) -> Path:
    path = Path(path).absolute()
    while not path.exists():
        path = path.parent
    return path


def store_checks(store: Path, session_bytes: int) -> list[dict]:
    """Free disk against three sessions, and the newest calibration's age; a missing store is not created."""
    if not Path(store).is_dir():
        where = _existing_parent(store)
        free = shutil.disk_usage(where).free
        what = "is not a folder" if Path(store).exists() else "does not exist (it is not created by doctor)"
        return [_check("disk", False, f"the store {store} {what}; {free / 1e9:.1f} GB free in {where}",
                       "give the store with --store DIR or $DOME_STORE"),
                _check("calibration", False, f"no store at {store}, so no calibration",
                       "run the daily calibration (dome calibrate daily) into the store")]
    free = shutil.disk_usage(store).free
    need = SESSIONS_OF_MARGIN * session_bytes
    out = [_check("disk", free >= need, f"{free / 1e9:.1f} GB free in {store} "
                  f"({SESSIONS_OF_MARGIN} sessions need {need / 1e9:.2f} GB)",
                  "free disk space or point --store at a larger disk")]
    catalog = Catalog(store)
    catalog.sync()
    latest = catalog.latest_calibration()
    if latest is None:
        out.append(_check("calibration", False, "no calibration in this store",
                          "run the daily calibration (dome calibrate daily)"))
    else:
        out.append(_check("calibration", not latest["stale"],
                          f"{latest['uid'][:8]} is {latest['age_hours']:.1f} h old (valid "
                          f"{latest['valid_hours']:.0f} h)", "run the daily calibration (dome calibrate daily)"))
    return out


def run_checks(store: Path, spec: str | None = None, options: dict | None = None,
               link_port: str | None = None) -> list[dict]:
    """Every check, in the order of the operator guide; UsageError for a rig named wrongly."""
    checks: list[dict] = []
    frame_bytes = PAPER_FRAME_BYTES
    if link_port:
        try:
            with McuLink.open_serial(link_port) as link:
                checks += controller_checks(link)
        except HardwareError as err:
            checks.append(_check("controller", False, err.message, err.hint))
    elif spec:
        try:
            with open_rig(spec, options) as handle:
                checks += controller_checks(handle.link)
                cams, frame_bytes = camera_checks(handle.cameras)
                checks += cams or [_check("cameras", False, "no camera answers", "check the camera network")]
        except UsageError:
            raise
        except DomeError as err:
            checks.append(_check("rig", False, err.message, err.hint))
    else:
        checks.append(_check("controller", False, "no rig or link named",
                             "give --sim, --rig PROVIDER or --link /dev/ttyACM0"))
    with contextlib.suppress(OSError):
        checks += store_checks(Path(store), frame_bytes * PAPER_STEPS)
    return checks


def verdict_code(checks: list[dict]) -> int:
    """0 on GO; else the exit code of the first check marked NO."""
    for c in checks:
        if not c["ok"]:
            name = "cameras" if c["check"].startswith("camera") else c["check"]
            return CHECK_CODES.get(name, EXIT_HARDWARE)
    return 0
