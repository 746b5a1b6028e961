"""Calibration sets in the store: versioned folders, never overwritten, with a validity window."""

from __future__ import annotations

import datetime as _dt
import json
import uuid
from pathlib import Path

from skin_model.io.calibration import LightCalibration

VALIDITY_HOURS = 24.0


def write_calibration(store_root: Path, lights: LightCalibration, cameras: dict, qc: dict) -> Path:
    """A new ``calibration/<time>/`` folder with lights.json, cameras.json and qc.json."""
    now = _dt.datetime.now(_dt.timezone.utc)
    folder = Path(store_root) / "calibration" / f"{now:%Y%m%dT%H%M%S%fZ}"
    folder.mkdir(parents=True, exist_ok=False)
    uid = str(uuid.uuid4())
    meta = {"uid": uid, "time": now.isoformat(), "valid_hours": VALIDITY_HOURS}
    lights.meta = {**lights.meta, **meta}
    (folder / "lights.json").write_text(json.dumps(lights.to_json(), indent=2))
    (folder / "cameras.json").write_text(json.dumps({**cameras, **meta}, indent=2))
    (folder / "qc.json").write_text(json.dumps({**qc, **meta}, indent=2, default=str))
    return folder


def latest_calibration(store_root: Path) -> Path | None:
    root = Path(store_root) / "calibration"
    if not root.is_dir():
        return None
    folders = sorted(p for p in root.iterdir() if (p / "lights.json").exists())
    return folders[-1] if folders else None


def calibration_age_hours(folder: Path) -> float:
    meta = json.loads((Path(folder) / "qc.json").read_text())
    t = _dt.datetime.fromisoformat(meta["time"])
    return (_dt.datetime.now(_dt.timezone.utc) - t).total_seconds() / 3600.0
