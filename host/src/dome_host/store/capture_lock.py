"""One capture at a time per store: ``<store>/capture.lock`` names who is capturing.

The lock file is created exclusively and holds the owner's pid (and, for the
daemon, the URL that answers ``POST /api/abort``), so ``dome capture abort``
knows whom to ask.  A lock left by a process that no longer exists (a daemon
killed with SIGKILL) is stale and is taken over, with a note of whose it was.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from dome_host.errors import UsageError

LOCK = "capture.lock"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def read_lock(store: Path) -> dict | None:
    """The live lock's contents, or None when no capture holds the store."""
    path = Path(store) / LOCK
    try:
        info = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return info if _alive(int(info.get("pid", -1))) else None


class CaptureLock:
    """``with CaptureLock(store, pid, url=None):`` around a capture."""

    def __init__(self, store: Path, pid: int, url: str | None = None):
        self.path = Path(store) / LOCK
        self.info = {"pid": pid, "url": url, "since": time.time()}
        self.replaced: dict | None = None

    def __enter__(self) -> "CaptureLock":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                holder = read_lock(self.path.parent)
                if holder is not None and holder["pid"] != self.info["pid"]:
                    raise UsageError(
                        f"another capture runs on this store (pid {holder['pid']}"
                        f"{', daemon ' + holder['url'] if holder.get('url') else ''})",
                        hint="wait for it to finish, or stop it with 'dome capture abort'") from None
                try:
                    self.replaced = json.loads(self.path.read_text())
                except (OSError, ValueError):
                    self.replaced = {}
                self.path.unlink(missing_ok=True)
                continue
            with os.fdopen(fd, "w") as fh:
                json.dump(self.info, fh)
            return self
        raise UsageError(f"cannot take the capture lock {self.path}", hint="remove it if no capture runs")

    def __exit__(self, *exc) -> None:
        try:
            if json.loads(self.path.read_text()).get("pid") == self.info["pid"]:
                self.path.unlink()
        except (OSError, ValueError):
            pass
