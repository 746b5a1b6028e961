"""The store's catalog: pseudonymous subjects, sessions and calibrations in one SQLite file.

``<store>/catalog.sqlite`` is an index over the store's folders, never the
only copy of anything: every row can be rebuilt from each session's documents
(manifest and last stop document, :func:`dome_formats.ledger.session_state`) and the
calibration folders (:meth:`Catalog.sync`).  Subjects are known by a
pseudonymous code only; the schema has no column a name could go in.

A capture asks the catalog for the calibration to use
(:meth:`Catalog.calibration_for_capture`): the newest set, refused when it is
older than its own validity window unless the technician gives a reason to
override, and that override is written into the session's manifest and row.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import sqlite3
from pathlib import Path

from dome_formats.ledger import SessionFormatError, read_manifest, session_state
from dome_formats.session import MANIFEST_FILE, SESSION_GLOB
from dome_host.errors import EXIT_DATA, DomeError, StoreError, UsageError
from dome_host.pseudonym import validate_pseudonym

CATALOG = "catalog.sqlite"
DEFAULT_VALID_HOURS = 24.0

SCHEMA = """
CREATE TABLE IF NOT EXISTS subjects (
    id TEXT PRIMARY KEY,            -- pseudonymous code, never a name
    created TEXT NOT NULL,
    skin_type TEXT,                 -- Fitzpatrick I..VI, as the study records it
    gender TEXT,
    age_years INTEGER
);
CREATE TABLE IF NOT EXISTS calibrations (
    uid TEXT PRIMARY KEY,
    time TEXT NOT NULL,             -- UTC, ISO 8601
    valid_hours REAL NOT NULL,
    folder TEXT NOT NULL            -- relative to the store
);
CREATE TABLE IF NOT EXISTS sessions (
    uid TEXT PRIMARY KEY,
    subject TEXT NOT NULL REFERENCES subjects(id),
    time TEXT NOT NULL,
    status TEXT NOT NULL,           -- capturing, complete, incomplete
    calibration_uid TEXT,
    calibration_override TEXT,      -- JSON of the override, NULL when the calibration was valid
    path TEXT NOT NULL,             -- relative to the store
    frames INTEGER,
    missing INTEGER,
    updated TEXT NOT NULL
);
"""


class StaleCalibration(DomeError):
    """The calibration a capture would use is older than its validity window (or absent)."""

    code = EXIT_DATA


def _now() -> _dt.datetime:
    return _dt.datetime.now(_dt.timezone.utc)


def check_pseudonym(subject_id: str) -> str:
    """The lab's pseudonym rule (:func:`dome_host.pseudonym.validate_pseudonym`)."""
    return validate_pseudonym(subject_id)


class Catalog:
    """One store's catalog.  Each call opens its own connection, so threads may share it."""

    def __init__(self, store_root: Path):
        self.store = Path(store_root)
        self.path = self.store / CATALOG
        try:
            self.store.mkdir(parents=True, exist_ok=True)
            with self._db() as db:
                db.executescript(SCHEMA)
        except (OSError, sqlite3.Error) as exc:
            raise StoreError(f"cannot open the catalog {self.path}: {exc}",
                             hint="check the store path and its permissions") from exc

    @contextlib.contextmanager
    def _db(self):
        db = sqlite3.connect(self.path, timeout=10.0)
        db.row_factory = sqlite3.Row
        try:
            with db:
                db.execute("PRAGMA foreign_keys = ON")
                yield db
        finally:
            db.close()

    # ---- subjects

    def add_subject(self, subject_id: str, skin_type: str | None = None, gender: str | None = None,
                    age_years: int | None = None) -> dict:
        """Register a pseudonymous subject (idempotent: an existing one is returned as is)."""
        check_pseudonym(subject_id)
        self._insert_subject(subject_id, skin_type, gender, age_years)
        return self.subject(subject_id)

    def _insert_subject(self, subject_id: str, skin_type: str | None = None, gender: str | None = None,
                        age_years: int | None = None) -> None:
        with self._db() as db:
            db.execute("INSERT OR IGNORE INTO subjects VALUES (?, ?, ?, ?, ?)",
                       (subject_id, _now().isoformat(), skin_type, gender, age_years))

    def subject(self, subject_id: str) -> dict | None:
        with self._db() as db:
            row = db.execute("SELECT * FROM subjects WHERE id = ?", (subject_id,)).fetchone()
        return dict(row) if row else None

    def subjects(self) -> list[dict]:
        with self._db() as db:
            return [dict(r) for r in db.execute("SELECT * FROM subjects ORDER BY id")]

    # ---- calibrations

    def add_calibration(self, uid: str, time: str, valid_hours: float, folder: str) -> None:
        with self._db() as db:
            db.execute("INSERT OR REPLACE INTO calibrations VALUES (?, ?, ?, ?)",
                       (uid, time, float(valid_hours), folder))

    def calibrations(self) -> list[dict]:
        with self._db() as db:
            rows = [dict(r) for r in db.execute("SELECT * FROM calibrations ORDER BY time DESC")]
        for row in rows:
            row["age_hours"] = (_now() - _dt.datetime.fromisoformat(row["time"])).total_seconds() / 3600
            row["stale"] = row["age_hours"] > row["valid_hours"]
        return rows

    def latest_calibration(self) -> dict | None:
        rows = self.calibrations()
        return rows[0] if rows else None

    def calibration_for_capture(self, override_reason: str | None = None) -> dict:
        """The calibration block of a new session's manifest; refuses a stale or missing set.

        With ``override_reason`` a stale (or missing) calibration is accepted
        and the block carries ``override: {reason, age_hours, valid_hours, time}``.
        The calibration folders are indexed first, so a set that ``dome calibrate
        daily`` has just written is the one found.
        """
        self.sync_calibrations()
        latest = self.latest_calibration()
        if latest is not None and not latest["stale"]:
            return {"uid": latest["uid"], "folder": str(Path("..") / ".." / latest["folder"]),
                    "age_hours": round(latest["age_hours"], 3), "valid_hours": latest["valid_hours"]}
        if latest is None:
            problem = "there is no calibration in this store"
        else:
            problem = (f"the newest calibration ({latest['uid']}, {latest['age_hours']:.1f} h old) is "
                       f"older than its validity window of {latest['valid_hours']:.0f} h")
        if not override_reason:
            raise StaleCalibration(
                f"capture refused: {problem}; nothing was captured",
                hint="run the daily calibration (dome calibrate daily), or give "
                     "--allow-stale-calibration REASON to capture anyway (the reason is recorded)")
        override = {"reason": override_reason, "time": _now().isoformat(),
                    "age_hours": None if latest is None else round(latest["age_hours"], 3),
                    "valid_hours": None if latest is None else latest["valid_hours"]}
        if latest is None:
            return {"uid": None, "folder": None, "override": override}
        return {"uid": latest["uid"], "folder": str(Path("..") / ".." / latest["folder"]),
                "age_hours": round(latest["age_hours"], 3), "valid_hours": latest["valid_hours"],
                "override": override}

    # ---- sessions

    def add_session(self, manifest: dict, path: Path) -> None:
        """Index a session from its manifest (``path`` is its folder)."""
        calib = manifest.get("calibration") or {}
        override = calib.get("override")
        # A session already on disk is indexed as it is (a calibration target's capture is not a
        # subject's pseudonym); new captures are checked by validate_pseudonym before they start.
        self._insert_subject(manifest["subject"])
        capture = manifest.get("capture") or {}
        with self._db() as db:
            db.execute("INSERT OR REPLACE INTO sessions VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                       (manifest["uid"], manifest["subject"], manifest["time"], manifest["status"],
                        calib.get("uid"), json.dumps(override) if override else None,
                        str(Path(path).resolve().relative_to(self.store.resolve())),
                        capture.get("frames"), capture.get("missing"), _now().isoformat()))

    def update_session(self, uid: str, status: str, frames: int | None = None,
                       missing: int | None = None) -> None:
        with self._db() as db:
            db.execute("UPDATE sessions SET status = ?, frames = ?, missing = ?, updated = ? "
                       "WHERE uid = ?", (status, frames, missing, _now().isoformat(), uid))

    def sessions(self, subject: str | None = None, status: str | None = None) -> list[dict]:
        query, args = "SELECT * FROM sessions WHERE 1 = 1", []
        if subject:
            query, args = query + " AND subject = ?", args + [subject]
        if status:
            query, args = query + " AND status = ?", args + [status]
        with self._db() as db:
            rows = [dict(r) for r in db.execute(query + " ORDER BY time", args)]
        for row in rows:
            row["calibration_override"] = json.loads(row["calibration_override"] or "null")
        return rows

    def find_session(self, ref: str) -> dict:
        """A session by uid, uid prefix, or folder path; UsageError if none or several match."""
        candidate = Path(ref)
        if (candidate / MANIFEST_FILE).exists():
            ref = read_manifest(candidate)["uid"]
        matches = [s for s in self.sessions() if s["uid"].startswith(ref)]
        if len(matches) != 1:
            found = "no session" if not matches else f"{len(matches)} sessions"
            raise UsageError(f"{found} in {self.store} match {ref!r}",
                             hint="give more of the uid, or the session folder (dome session list)")
        row = matches[0]
        row["folder"] = str(self.store / row["path"])
        return row

    # ---- rebuilding from the folders

    def sync_calibrations(self) -> int:
        """Index every complete calibration set (``calibration/*/qc.json`` with a uid); returns the count."""
        n_cal = 0
        for qc in sorted(self.store.glob("calibration/*/qc.json")):
            try:
                meta = json.loads(qc.read_text())
            except ValueError:
                continue        # a set being written: qc.json is its last file
            if "uid" in meta and "time" in meta:
                self.add_calibration(meta["uid"], meta["time"],
                                     meta.get("valid_hours", DEFAULT_VALID_HOURS),
                                     str(qc.parent.relative_to(self.store)))
                n_cal += 1
        return n_cal

    def sync(self) -> dict:
        """Index every calibration folder and session folder of the store; returns counts."""
        n_cal = self.sync_calibrations()
        n_ses = 0
        for doc in sorted(self.store.glob(f"{SESSION_GLOB}/{MANIFEST_FILE}")):
            try:
                self.add_session(session_state(doc.parent).view(), doc.parent)
                n_ses += 1
            except (SessionFormatError, KeyError):
                continue        # a half-made folder; `dome session validate` names it
        return {"calibrations": n_cal, "sessions": n_ses}
