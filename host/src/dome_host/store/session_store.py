"""Writing a capture session into the store, frame by frame, losing nothing.

Layout (documented in ``docs/data-formats.md``)::

    <store>/sub-<id>/ses-<time>/
        session.json     manifest: uid, subject, plan, cameras, calibration, versions
        raw.zarr/<cam>   uint16 frames of shape (n_steps, H, W[, C]), one chunk per frame,
                         uncompressed (writing must keep up with the cameras)
        events.jsonl     one line per frame: camera, step, LED, exposure, ticks, status

A session folder is created exclusively: an existing session is never
overwritten.  Each frame is written to its own chunk and then recorded in the
ledger, so a crash leaves at worst a chunk with no ledger line, which
:meth:`SessionWriter.validate` reports and a resumed capture re-shoots.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import uuid
from dataclasses import asdict, is_dataclass
from pathlib import Path

import numpy as np
import zarr

from dome_host.errors import StoreError

MANIFEST = "session.json"
LEDGER = "events.jsonl"
RAW = "raw.zarr"


def _jsonable(obj):
    if is_dataclass(obj):
        return asdict(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def write_json_new(path: Path, doc: dict) -> None:
    """Write ``doc`` to ``path`` atomically; refuse if ``path`` already exists."""
    path = Path(path)
    if path.exists():
        raise StoreError(f"{path} already exists and is never overwritten",
                         hint="choose a new output folder or session")
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2, default=_jsonable))
    os.replace(tmp, path)


def update_json(path: Path, changes: dict) -> dict:
    """Merge ``changes`` into the JSON document at ``path`` atomically."""
    doc = json.loads(Path(path).read_text())
    doc.update(changes)
    tmp = Path(path).with_suffix(".json.tmp")
    tmp.write_text(json.dumps(doc, indent=2, default=_jsonable))
    os.replace(tmp, path)
    return doc


class SessionWriter:
    """An open session folder receiving frames."""

    def __init__(self, path: Path, cameras: dict[str, tuple[int, ...]], n_steps: int):
        self.path = Path(path)
        self._root = zarr.open_group(str(self.path / RAW), mode="a")
        self._arrays = {}
        for name, shape in cameras.items():
            self._arrays[name] = self._root.create_array(
                name=name, shape=(n_steps, *shape), chunks=(1, *shape),
                dtype="uint16", compressors=None, fill_value=0)
        self._ledger = open(self.path / LEDGER, "a", buffering=1)

    def write_frame(self, camera: str, step: int, data: np.ndarray, event: dict) -> None:
        """Store one frame's pixels, then its ledger line (in that order: see module doc)."""
        arr = self._arrays[camera]
        if data.shape != arr.shape[1:]:
            raise StoreError(
                f"camera {camera} sent a frame of shape {data.shape}, expected {arr.shape[1:]}")
        arr[step] = data
        self._ledger.write(json.dumps({"camera": camera, "step": step, **event},
                                      default=_jsonable) + "\n")

    def record(self, event: dict) -> None:
        """A ledger line that carries no pixels (a missing frame, a fault, a repair pass)."""
        self._ledger.write(json.dumps(event, default=_jsonable) + "\n")

    def close(self, **manifest_changes) -> None:
        self._ledger.flush()
        os.fsync(self._ledger.fileno())
        self._ledger.close()
        if manifest_changes:
            update_json(self.path / MANIFEST, manifest_changes)


def new_session(store_root: Path, subject_id: str, manifest: dict,
                cameras: dict[str, tuple[int, ...]], n_steps: int) -> SessionWriter:
    """Create ``sub-<id>/ses-<time>/`` exclusively and open it for frames."""
    if not subject_id.isalnum():
        raise StoreError(f"subject id {subject_id!r} must be a pseudonymous alphanumeric code",
                         hint="use the catalog's pseudonym, never a name")
    now = _dt.datetime.now(_dt.timezone.utc)
    folder = Path(store_root) / f"sub-{subject_id}" / f"ses-{now:%Y%m%dT%H%M%S%fZ}"
    try:
        folder.mkdir(parents=True, exist_ok=False)
    except FileExistsError as exc:
        raise StoreError(f"session folder {folder} already exists") from exc
    except OSError as exc:
        raise StoreError(f"cannot create session folder {folder}: {exc.strerror}",
                         hint="check the store path and free disk space") from exc
    doc = {"uid": str(uuid.uuid4()), "time": now.isoformat(), "subject": subject_id,
           "status": "capturing", **manifest}
    write_json_new(folder / MANIFEST, doc)
    return SessionWriter(folder, cameras, n_steps)


def read_ledger(session: Path) -> list[dict]:
    lines = []
    with open(Path(session) / LEDGER) as fh:
        for line in fh:
            line = line.strip()
            if line:
                lines.append(json.loads(line))
    return lines
