"""Writing a capture session into the store, frame by frame, losing nothing.

The documents and their fields are declared in :mod:`dome_formats.session`
(tables in ``docs/data-formats.md``)::

    <store>/sub-<id>/ses-<time>/
        session.json     the manifest, written once: uid, subject, plan, cameras, calibration, versions
        raw.zarr/<cam>   uint16 frames of shape (n_steps, H, W[, C]), one chunk per frame,
                         uncompressed (writing must keep up with the cameras)
        events.jsonl     the ledger: a run start, one line per frame, notes, a run stop

A session folder is created exclusively: an existing session is never
overwritten, and its manifest is never rewritten: a run that ends appends a
stop document with the session's state.  Each frame is written to its own
chunk and then recorded in the ledger, so a crash leaves at worst a chunk with
no ledger line, which ``dome session validate`` reports and a resumed capture
re-shoots.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import json
import os
import threading
import time
import uuid
from dataclasses import asdict, is_dataclass
from pathlib import Path

import numpy as np
import zarr

from dome_formats.ledger import read_ledger as read_ledger_of, read_manifest
from dome_formats.session import (LEDGER_FILE as LEDGER, MANIFEST_FILE as MANIFEST, RAW_DIR as RAW,
                                  SESSION_PREFIX, SUBJECT_PREFIX, LineStatus, SessionStatus)
from dome_host.errors import StoreError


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


class SessionWriter:
    """An open session folder receiving frames; safe to call from several writer threads.

    Pixels go straight into the frame's Zarr chunk file (the array's codec is
    the plain little-endian ``bytes`` codec, so a chunk file is exactly the
    frame's bytes): this keeps up with 16 cameras where a chunk write through
    Zarr's own machinery does not.  The ledger is one ``O_APPEND`` write per
    line, so concurrent writers never interleave and a crash leaves whole
    lines; a write that fails half-way (a full disk) is cut back to the last
    whole line.  A frame already stored is never written again.
    """

    def __init__(self, path: Path, cameras: dict[str, tuple[int, ...]], n_steps: int,
                 existing: bool = False):
        self.path = Path(path)
        self._root = zarr.open_group(str(self.path / RAW), mode="a")
        self._arrays = {}
        for name, shape in cameras.items():
            if existing and name in self._root:
                self._arrays[name] = zarr.open_array(str(self.path / RAW / name), mode="r")
            else:
                self._arrays[name] = self._root.create_array(
                    name=name, shape=(n_steps, *shape), chunks=(1, *shape),
                    dtype="uint16", compressors=None, fill_value=0)
        self._lock = threading.Lock()
        self._stored: set = read_ledger_of(self.path).stored() if existing else set()
        self.run: str | None = None
        self._expected = len(cameras) * n_steps
        self._ledger_fd = os.open(self.path / LEDGER, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)

    @classmethod
    def reopen(cls, path: Path) -> "SessionWriter":
        """Open an existing session to add the frames it still misses (see ``session.resume``)."""
        path = Path(path)
        manifest = read_manifest(path)
        shapes = {name: tuple(int(x) for x in zarr.open_array(str(path / RAW / name), mode="r").shape[1:])
                  for name in manifest.get("cameras", {})}
        repair_ledger_tail(path)
        return cls(path, shapes, len(manifest.get("steps", [])), existing=True)

    def frame_shape(self, camera: str) -> tuple[int, ...]:
        return tuple(self._arrays[camera].shape[1:])

    def is_stored(self, camera: str, step: int) -> bool:
        return (camera, step) in self._stored

    def chunk_path(self, camera: str, step: int) -> Path:
        arr = self._arrays[camera]
        key = arr.metadata.encode_chunk_key((step,) + (0,) * (arr.ndim - 1))
        return self.path / RAW / camera / key

    def write_frame(self, camera: str, step: int, data: np.ndarray, event: dict) -> None:
        """Store one frame's pixels, then its ledger line (in that order: see module doc)."""
        arr = self._arrays[camera]
        if data.shape != arr.shape[1:]:
            raise StoreError(
                f"camera {camera} sent a frame of shape {data.shape}, expected {arr.shape[1:]}")
        if not 0 <= step < arr.shape[0]:
            raise StoreError(f"step {step} is outside this session's {arr.shape[0]} steps")
        with self._lock:
            if (camera, step) in self._stored:
                raise StoreError(f"frame ({camera}, step {step}) is already stored and is never "
                                 "overwritten", hint="this is a bug in the caller; the stored frame is kept")
        self._write_chunk(self.chunk_path(camera, step), np.ascontiguousarray(data, dtype="<u2"))
        self._append({"camera": camera, "step": step, **event})
        with self._lock:
            self._stored.add((camera, step))

    def _write_chunk(self, path: Path, data: np.ndarray) -> None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            try:
                view = memoryview(data).cast("B")
                while view:
                    view = view[os.write(fd, view):]
            finally:
                os.close(fd)
        except OSError as exc:
            with contextlib.suppress(OSError):
                path.unlink()
            raise self._store_failure(exc) from exc

    def _append(self, event: dict) -> None:
        line = (json.dumps(event, default=_jsonable) + "\n").encode()
        with self._lock:
            start = os.fstat(self._ledger_fd).st_size
            try:
                if os.write(self._ledger_fd, line) != len(line):
                    raise OSError(errno.ENOSPC, "short write")
            except OSError as exc:
                with contextlib.suppress(OSError):
                    os.ftruncate(self._ledger_fd, start)   # back to the last whole line
                raise self._store_failure(exc) from exc

    def _store_failure(self, exc: OSError) -> StoreError:
        kept = len(self._stored)
        if exc.errno in (errno.ENOSPC, errno.EDQUOT):
            return StoreError(
                f"the store's disk is full ({self.path}); {kept} frames are stored and consistent",
                hint="free disk space, then resume the session (dome session resume)")
        return StoreError(f"cannot write to the session store {self.path}: {exc.strerror or exc}; "
                          f"{kept} frames are stored and consistent",
                          hint="check the store's disk, then resume the session (dome session resume)")

    @property
    def frames_stored(self) -> int:
        return len(self._stored)

    def record(self, event: dict) -> None:
        """A ledger line that carries no pixels (a missing frame, a fault, a repair pass)."""
        self._append(event)

    def start_run(self, resumed: bool = False, **facts) -> str:
        """Append a run start document (``started``, or ``resumed``); returns the run's uid."""
        self.run = str(uuid.uuid4())
        status = LineStatus.RESUMED if resumed else LineStatus.STARTED
        self._append({"status": status.value, "run": self.run, "host_time": time.time(), **facts})
        return self.run

    def close(self, status: str | None = None, capture: dict | None = None, reason: str = "") -> None:
        """End the run: with ``status`` (complete or incomplete) append its stop document, then
        flush and close the ledger.  The manifest is never rewritten.

        ``capture`` holds the counts (``frames``, ``missing``, ``passes``, ``wall_s``); frames and
        missing default to what this writer knows is stored.
        """
        if self._ledger_fd < 0:
            return
        try:
            if status is not None:
                counts = {"frames": self.frames_stored, "missing": self._expected - self.frames_stored,
                          "passes": None, "wall_s": None, **(capture or {})}
                self._append({"status": LineStatus.STOPPED.value, "run": self.run,
                              "host_time": time.time(), "exit_status": SessionStatus(status).value,
                              "reason": reason, "capture": counts})
        finally:
            with contextlib.suppress(OSError):
                os.fsync(self._ledger_fd)
            os.close(self._ledger_fd)
            self._ledger_fd = -1


def new_session(store_root: Path, subject_id: str, manifest: dict,
                cameras: dict[str, tuple[int, ...]], n_steps: int) -> SessionWriter:
    """Create ``sub-<id>/ses-<time>/`` exclusively and open it for frames."""
    if not subject_id.isalnum():
        raise StoreError(f"subject id {subject_id!r} must be a pseudonymous alphanumeric code",
                         hint="use the catalog's pseudonym, never a name")
    now = _dt.datetime.now(_dt.timezone.utc)
    folder = Path(store_root) / f"{SUBJECT_PREFIX}{subject_id}" / f"{SESSION_PREFIX}{now:%Y%m%dT%H%M%S%fZ}"
    try:
        folder.mkdir(parents=True, exist_ok=False)
    except FileExistsError as exc:
        raise StoreError(f"session folder {folder} already exists") from exc
    except OSError as exc:
        raise StoreError(f"cannot create session folder {folder}: {exc.strerror}",
                         hint="check the store path and free disk space") from exc
    doc = {"uid": str(uuid.uuid4()), "time": now.isoformat(), "subject": subject_id,
           "status": SessionStatus.CAPTURING.value, **manifest}
    write_json_new(folder / MANIFEST, doc)
    writer = SessionWriter(folder, cameras, n_steps)
    writer.start_run()
    return writer


def record_scan(session: Path, mesh: str) -> None:
    """Note in the ledger that the face scanner's mesh (``mesh``, relative to the session) was added."""
    repair_ledger_tail(session)
    fd = os.open(Path(session) / LEDGER, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, (json.dumps({"status": LineStatus.SCAN.value, "host_time": time.time(),
                                  "scan": mesh}) + "\n").encode())
    finally:
        os.close(fd)


def read_ledger(session: Path) -> list[dict]:
    """Every whole line of the ledger that parses (the rule of :mod:`dome_formats.ledger`)."""
    return read_ledger_of(session).entries


def repair_ledger_tail(session: Path) -> int:
    """Cut an unterminated last ledger line away; returns the bytes removed (0 if none)."""
    path = Path(session) / LEDGER
    if not path.exists():
        return 0
    data = path.read_bytes()
    keep = data.rfind(b"\n") + 1
    if keep == len(data):
        return 0
    with open(path, "r+b") as fh:
        fh.truncate(keep)
    return len(data) - keep
