"""Calibration sets in the store: versioned folders, never overwritten, with a validity window.

``<store>/calibration/<UTC time>/`` holds one complete set (``lights.json``,
``cameras.json``, ``qc.json`` and, from the daily routine, ``fiber.json``);
a run that failed leaves only ``<UTC time>-failed/qc.json`` so that the
report can show it, and the last good set stays the one in force.  Folders
are created exclusively and files written to a temporary name, then renamed.

:func:`calibration_status` is what capture checks before it starts.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from dome_formats.calibration import CALIBRATION_DIR, CAMERAS, FAILED_SUFFIX, LIGHTS, QC, check_schema
from skin_model.io.calibration import LightCalibration

VALIDITY_HOURS = 24.0


def _now() -> _dt.datetime:
    return _dt.datetime.now(_dt.timezone.utc)


def read_qc(folder: Path) -> dict:
    """The set's qc.json, refused if of another schema version."""
    doc = json.loads((Path(folder) / QC.name).read_text())
    check_schema(doc, QC, Path(folder) / QC.name)
    return doc


def read_cameras_doc(folder: Path) -> dict:
    """The set's cameras.json as written, refused if of another schema version."""
    doc = json.loads((Path(folder) / CAMERAS.name).read_text())
    check_schema(doc, CAMERAS, Path(folder) / CAMERAS.name)
    return doc


def _write(path: Path, doc) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2, default=_jsonable))
    os.replace(tmp, path)


def _jsonable(x):
    if hasattr(x, "tolist"):
        return x.tolist()
    return str(x)


def _new_folder(store_root: Path, suffix: str = "") -> tuple[Path, _dt.datetime]:
    now = _now()
    root = Path(store_root) / CALIBRATION_DIR
    root.mkdir(parents=True, exist_ok=True)
    folder = root / f"{now:%Y%m%dT%H%M%S%fZ}{suffix}"
    folder.mkdir(exist_ok=False)          # never overwrite a set
    return folder, now


def write_calibration(store_root: Path, lights: LightCalibration, cameras: dict, qc: dict,
                      extra: dict[str, dict] | None = None, valid_hours: float = VALIDITY_HOURS) -> Path:
    """A new ``calibration/<time>/`` folder with lights.json, cameras.json, qc.json and ``extra`` files.

    ``extra`` maps a file name (e.g. ``fiber.json``) to its JSON document.
    """
    folder, now = _new_folder(store_root)
    meta = {"uid": str(uuid.uuid4()), "time": now.isoformat(), "valid_hours": valid_hours}
    lights.meta = {**lights.meta, **meta}
    _write(folder / LIGHTS.name, lights.to_json())
    _write(folder / CAMERAS.name, {"schema": CAMERAS.schema, **cameras, **meta})
    for name, doc in (extra or {}).items():
        _write(folder / name, {**doc, **meta})
    _write(folder / QC.name, {"schema": QC.schema, **qc, **meta})   # last: a set is complete once qc.json exists
    return folder


def write_failed_attempt(store_root: Path, qc: dict) -> Path:
    """``calibration/<time>-failed/qc.json``: what failed and why; nothing else is written."""
    folder, now = _new_folder(store_root, FAILED_SUFFIX)
    _write(folder / QC.name, {"schema": QC.schema, **qc, "time": now.isoformat(), "verdict": "fail"})
    return folder


def calibration_sets(store_root: Path) -> list[Path]:
    """Complete sets, oldest first."""
    root = Path(store_root) / CALIBRATION_DIR
    if not root.is_dir():
        return []
    return sorted(p for p in root.iterdir()
                  if (p / LIGHTS.name).exists() and (p / QC.name).exists())


def latest_calibration(store_root: Path) -> Path | None:
    sets = calibration_sets(store_root)
    return sets[-1] if sets else None


def calibration_age_hours(folder: Path, now: _dt.datetime | None = None) -> float:
    meta = read_qc(folder)
    t = _dt.datetime.fromisoformat(meta["time"])
    return ((now or _now()) - t).total_seconds() / 3600.0


@dataclass
class CalibrationStatus:
    """``state`` is ``ok``, ``stale`` or ``missing``; ``reasons`` say why, in words for the technician."""

    state: str
    reasons: list[str] = field(default_factory=list)
    folder: Path | None = None
    age_hours: float | None = None

    def __bool__(self) -> bool:
        return self.state == "ok"

    def to_json(self) -> dict:
        return {"state": self.state, "reasons": self.reasons,
                "folder": None if self.folder is None else str(self.folder), "age_hours": self.age_hours}


def calibration_status(store_root: Path, now: _dt.datetime | None = None) -> CalibrationStatus:
    """Whether capture may use the latest calibration set: ok, stale or missing, with reasons."""
    folder = latest_calibration(store_root)
    if folder is None:
        return CalibrationStatus("missing", [f"no calibration set in {Path(store_root) / CALIBRATION_DIR}: "
                                             "run `dome calibrate daily`"])
    qc = read_qc(folder)
    age = calibration_age_hours(folder, now)
    valid = float(qc.get("valid_hours", VALIDITY_HOURS))
    reasons = []
    if age > valid:
        reasons.append(f"the calibration {folder.name} is {age:.1f} h old, over its {valid:g} h validity: "
                       "run `dome calibrate daily` before capturing")
    root = Path(store_root) / CALIBRATION_DIR
    failed_since = [p.name for p in sorted(root.iterdir()) if p.name.endswith(FAILED_SUFFIX) and p.name > folder.name]
    if failed_since:
        reasons.append(f"the last daily run failed ({failed_since[-1]}); the set of {folder.name} is still in force")
    for led, why in qc.get("flagged_leds", []):
        reasons.append(f"LED {led}: {why}")
    state = "stale" if age > valid else "ok"
    if state == "ok":
        reasons.insert(0, f"calibration {folder.name}, {age:.1f} h old (valid {valid:g} h)")
    return CalibrationStatus(state, reasons, folder, age)
