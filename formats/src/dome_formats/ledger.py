"""Reading a session's ledger and its final state: one reader, one rule for a torn last line.

The writer appends each ledger line with one ``O_APPEND`` write, so a crash
can leave only the *last* line cut short.  The rule, the same for every
reader (the validator, resume, processing):

* an unterminated last line is a write cut short: it is **not part of the
  ledger**, whatever it holds.  Its frame's pixels may be in raw.zarr, but
  a frame is stored only if its ``ok`` line is whole, so the frame counts as
  missing and a resume shoots it again.  Readers report its length
  (``torn_bytes``); resume cuts it away before appending;
* a whole line that does not parse is damage (not a crash mid-write): it is
  left out and its line number reported (``bad_lines``), and the validator
  calls the session inconsistent.

A frame is in the store if and only if the ledger has an ``ok`` line for
its ``(camera, step)``: :meth:`Ledger.stored` is that set, computed here
only.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from dome_formats.session import (FRAME_STATUSES, LEDGER_FILE, MANIFEST_FILE, START_STATUSES, LineStatus,
                                  SessionStatus)


class SessionFormatError(ValueError):
    """A session folder whose manifest cannot be read."""


@dataclass
class Ledger:
    """The whole lines of a session's ledger, in order.

    ``entries``: every whole line that parses; ``bad_lines``: 1-based numbers
    of whole lines that do not; ``torn_bytes``: the length of an unterminated
    last line (0 if none).
    """

    entries: list[dict] = field(default_factory=list)
    bad_lines: list[int] = field(default_factory=list)
    torn_bytes: int = 0

    def frame_events(self) -> list[dict]:
        """The lines about frames (ok, rejected, missing), in ledger order."""
        return [e for e in self.entries if e.get("status") in FRAME_STATUSES and "camera" in e]

    def stored(self) -> set[tuple[str, int]]:
        """The (camera, step) pairs whose frame is in the store: those with an ``ok`` line."""
        return {(e["camera"], e["step"]) for e in self.entries
                if e.get("status") == LineStatus.OK.value and "camera" in e and "step" in e}

    def last_run_document(self) -> dict | None:
        """The last start or stop document, or None when the ledger has neither."""
        for e in reversed(self.entries):
            if e.get("status") in START_STATUSES or e.get("status") == LineStatus.STOPPED.value:
                return e
        return None

    def stop(self) -> dict | None:
        """The last stop document, or None if no run has stopped."""
        return next((e for e in reversed(self.entries) if e.get("status") == LineStatus.STOPPED.value), None)

    def scan(self) -> str | None:
        """The scan mesh of the last scan note (relative to the session), or None."""
        return next((e["scan"] for e in reversed(self.entries) if e.get("status") == LineStatus.SCAN.value),
                    None)


def parse_ledger(data: bytes) -> Ledger:
    """The :class:`Ledger` of a ledger file's bytes (see the module's rule)."""
    ledger = Ledger()
    keep = data.rfind(b"\n") + 1
    ledger.torn_bytes = len(data) - keep
    for number, raw in enumerate(data[:keep].split(b"\n")[:-1], start=1):
        text = raw.strip()
        if not text:
            continue
        try:
            entry = json.loads(text)
        except ValueError:
            ledger.bad_lines.append(number)
            continue
        if isinstance(entry, dict):
            ledger.entries.append(entry)
        else:
            ledger.bad_lines.append(number)
    return ledger


def read_ledger(session: Path) -> Ledger:
    """The ledger of the session folder ``session``; an empty one when it has none yet."""
    path = Path(session) / LEDGER_FILE
    try:
        return parse_ledger(path.read_bytes())
    except FileNotFoundError:
        return Ledger()


def read_manifest(session: Path) -> dict:
    """The manifest of ``session``; :class:`SessionFormatError` naming the folder if unreadable."""
    path = Path(session) / MANIFEST_FILE
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError as exc:
        raise SessionFormatError(f"{session} is not a session folder (no {MANIFEST_FILE})") from exc
    except (OSError, ValueError) as exc:
        raise SessionFormatError(f"{session} has no readable {MANIFEST_FILE}: {exc}") from exc
    if not isinstance(doc, dict):
        raise SessionFormatError(f"{path} is not a JSON object")
    return doc


@dataclass
class SessionState:
    """A session as its documents say it is now: the manifest, the ledger and the final state.

    ``status`` is the last stop document's exit status, ``capturing`` while
    a run has started and not stopped, or (for sessions written before the
    stop document) the manifest's own; ``capture`` the counts likewise.
    """

    manifest: dict
    ledger: Ledger
    status: str
    capture: dict | None
    scan: str | None

    def view(self) -> dict:
        """The manifest with the final state folded in (``status``, ``capture``, ``scan``)."""
        out = dict(self.manifest, status=self.status)
        if self.capture is not None:
            out["capture"] = self.capture
        if self.scan is not None:
            out["scan"] = self.scan
        return out


def session_state(session: Path) -> SessionState:
    """Read ``session``'s manifest and ledger and say where it stands (see :class:`SessionState`)."""
    manifest = read_manifest(session)
    ledger = read_ledger(session)
    last = ledger.last_run_document()
    stop = ledger.stop()
    if last is None:
        status = manifest.get("status", SessionStatus.CAPTURING.value)
    elif last.get("status") == LineStatus.STOPPED.value:
        status = last["exit_status"]
    else:
        status = SessionStatus.CAPTURING.value
    capture = stop.get("capture") if stop is not None else manifest.get("capture")
    return SessionState(manifest, ledger, status, capture, ledger.scan() or manifest.get("scan"))
