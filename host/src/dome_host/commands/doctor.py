"""``dome doctor``: is this dome fit to capture?  Go or no-go, check by check.

Checks, each with a plain verdict and what to do: the controller link and
its command dictionary (schema hash against this host's), its state (a
latched shutdown and why), the clock mapping's quality, every camera (it
answers and says what frames it gives), the store's free disk space against
a session's size, and the calibration's age against its validity window.
"""

from __future__ import annotations

import contextlib
import shutil
from pathlib import Path

from dome_host.catalog import Catalog
from dome_host.commands.capture import add_store_argument
from dome_host.rigs.providers import add_rig_arguments, open_rig, parse_options, rig_spec
from dome_host.errors import DomeError, HardwareError
from dome_host.mcu.link import McuLink, shutdown_text
from dome_host.protocol.dictionary import SCHEMA_HASH
from dome_host.protocol.states import ControllerState

# A session: 300 frames per camera; at the paper's 1300 x 1030 x 16 bit, ~0.8 GB a camera.
SESSIONS_OF_MARGIN = 3
MAX_CLOCK_RMS_US = 200.0


def register(nouns) -> None:
    parser = nouns.add_parser("doctor", help="check the controller, cameras, clock, disk and calibration")
    add_store_argument(parser)
    add_rig_arguments(parser)
    parser.add_argument("--link", help="check only the controller on this serial port (no cameras)")
    parser.set_defaults(handler=doctor)


def _check(name: str, ok: bool, detail: str, hint: str = "") -> dict:
    return {"check": name, "ok": bool(ok), "detail": detail, "hint": "" if ok else hint}


def controller_checks(link) -> list[dict]:
    out = []
    try:
        ident = link.identity or link.identify()
    except DomeError as err:
        return [_check("controller", False, err.message, err.hint)]
    out.append(_check("controller", True, f"protocol v{ident.protocol_version}, reset cause {ident.reset_cause}"))
    out.append(_check("dictionary", ident.schema_hash == SCHEMA_HASH,
                      f"schema {ident.schema_hash:08x} (host {SCHEMA_HASH:08x})", "flash matching firmware"))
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


def store_checks(store: Path, session_bytes: int) -> list[dict]:
    store.mkdir(parents=True, exist_ok=True)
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


def doctor(args) -> dict:
    checks: list[dict] = []
    frame_bytes = 16 * 1300 * 1030 * 2
    n_steps = 300
    spec = rig_spec(args)
    if args.link:
        try:
            with McuLink.open_serial(args.link) as link:
                checks += controller_checks(link)
        except HardwareError as err:
            checks.append(_check("controller", False, err.message, err.hint))
    elif spec:
        try:
            with open_rig(spec, parse_options(args.rig_opt)) as handle:
                checks += controller_checks(handle.link)
                cams, frame_bytes = camera_checks(handle.cameras)
                checks += cams or [_check("cameras", False, "no camera answers", "check the camera network")]
        except DomeError as err:
            checks.append(_check("rig", False, err.message, err.hint))
    else:
        checks.append(_check("controller", False, "no rig or link named",
                             "give --sim, --rig PROVIDER or --link /dev/ttyACM0"))
    with contextlib.suppress(OSError):
        checks += store_checks(args.store, frame_bytes * n_steps)
    go = all(c["ok"] for c in checks)
    for c in checks:
        print(f"{'ok ' if c['ok'] else 'NO '} {c['check']:<14} {c['detail']}"
              + (f"\n     what to do: {c['hint']}" if c["hint"] else ""))
    print("GO: fit to capture" if go else "NO-GO: fix the checks marked NO")
    return {"ok": go, "go": go, "checks": checks}
