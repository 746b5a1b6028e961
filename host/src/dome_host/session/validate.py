"""``dome session validate``: check every ledger line against raw.zarr and the manifest.

The rule of the store (docs/data-formats.md): a frame is in the store if and
only if the ledger has an ``ok`` line for its ``(camera, step)``.  This check
holds the folder to it:

* **missing**: a (camera, step) of the manifest with no ``ok`` line;
* **duplicated**: more than one ``ok`` line for the same (camera, step);
* **corrupt**: an ``ok`` line whose chunk file is absent, of the wrong size,
  fails its CRC-32, or holds values beyond the camera's saturation; or whose
  LED and exposure disagree with the manifest's step;
* **unrecorded chunks**: chunk files with no ``ok`` line (a crash between
  pixels and ledger): harmless, a resume writes them again;
* **bad ledger lines**: whole lines that do not parse (damage);
* **a torn last line** (a crash mid-write) is not part of the ledger
  (:mod:`dome_formats.ledger`): its frame counts as missing, and its length
  is reported (``torn_ledger_bytes``).
"""

from __future__ import annotations

import json
import zlib
from collections import Counter
from pathlib import Path

import numpy as np

from dome_formats.ledger import SessionFormatError, session_state
from dome_formats.session import LineStatus, RAW_DIR as RAW, raw_chunk_key
from dome_host.errors import DomeError, EXIT_DATA

MAX_LISTED = 50


class SessionInvalid(DomeError):
    code = EXIT_DATA


def _chunk_file(session: Path, camera: str, step: int, ndim: int) -> Path:
    return Path(session) / RAW / camera / raw_chunk_key(step, ndim - 1)


def _check_chunk(session: Path, event: dict, shape: tuple, saturation: int) -> str | None:
    path = _chunk_file(session, event["camera"], event["step"], len(shape) + 1)
    if not path.exists():
        return "its chunk file is absent"
    data = path.read_bytes()
    expected = int(np.prod(shape)) * 2
    if len(data) != expected:
        return f"its chunk has {len(data)} bytes, expected {expected}"
    if "crc32" in event and zlib.crc32(data) != event["crc32"]:
        return "its pixels fail their CRC-32 (changed after capture)"
    if saturation and int(np.frombuffer(data, dtype="<u2").max()) > saturation:
        return f"it holds values beyond the camera's saturation ({saturation})"
    return None


def validate_session(session: Path) -> dict:
    """A report of the session's consistency; ``ok`` is True when nothing is wrong."""
    session = Path(session)
    try:
        state = session_state(session)
    except SessionFormatError as exc:
        raise SessionInvalid(str(exc), hint="give the path of a session folder (sub-<id>/ses-<time>)") from exc
    manifest, ledger = state.manifest, state.ledger
    cameras = manifest.get("cameras", {})
    steps = {s["index"]: s for s in manifest.get("steps", [])}
    shapes = {}
    for name in cameras:
        try:
            meta = json.loads((session / RAW / name / "zarr.json").read_text())
            shapes[name] = tuple(meta["shape"][1:])
        except (OSError, ValueError, KeyError):
            shapes[name] = None
    bad_lines = ledger.bad_lines
    ok_lines = [e for e in ledger.frame_events() if e["status"] == LineStatus.OK.value]
    counts = Counter((e.get("camera"), e.get("step")) for e in ok_lines)
    recorded = ledger.stored()
    expected = {(name, index) for name in cameras for index in steps}
    problems: list[str] = [f"ledger line {n} does not parse (the line is damaged)" for n in bad_lines]
    corrupt, foreign = [], []
    checked = set()
    for event in ok_lines:
        pair = (event.get("camera"), event.get("step"))
        if pair not in expected:
            foreign.append(pair)
            problems.append(f"ledger stores {pair}, which the manifest has no place for")
            continue
        if pair in checked:
            continue
        checked.add(pair)
        step = steps[pair[1]]
        why = None
        if event.get("led") != step["led"] or event.get("exposure_us") != step["exposure_us"]:
            why = (f"the ledger says LED {event.get('led')} at {event.get('exposure_us')} us, the "
                   f"manifest's step is LED {step['led']} at {step['exposure_us']} us")
        elif shapes[pair[0]] is None:
            why = f"raw.zarr has no array for camera {pair[0]}"
        else:
            why = _check_chunk(session, event, shapes[pair[0]], cameras[pair[0]].get("saturation", 0))
        if why:
            corrupt.append(pair)
            problems.append(f"frame {pair[0]} step {pair[1]}: {why}")
    duplicated = sorted(p for p, n in counts.items() if n > 1)
    problems += [f"frame {c} step {s} has {counts[(c, s)]} ok lines" for c, s in duplicated]
    missing = sorted(expected - recorded)
    unrecorded = 0
    for name, shape in shapes.items():
        if shape is None:
            continue
        root = session / RAW / name / "c"
        if root.is_dir():
            unrecorded += sum(1 for p in root.iterdir() if p.name.isdigit() and (name, int(p.name)) not in recorded)
    report = {
        "session": str(session), "uid": manifest.get("uid"), "status": state.status,
        "expected": len(expected), "stored": len(recorded & expected),
        "missing": len(missing), "duplicated": len(duplicated), "corrupt": len(corrupt),
        "foreign": len(foreign), "bad_ledger_lines": len(bad_lines), "torn_ledger_bytes": ledger.torn_bytes,
        "unrecorded_chunks": unrecorded,
        "missing_frames": [list(p) for p in missing[:MAX_LISTED]],
        "problems": problems[:MAX_LISTED],
    }
    report["ok"] = not (missing or duplicated or corrupt or foreign or bad_lines)
    report["complete_and_consistent"] = report["ok"]
    return report
