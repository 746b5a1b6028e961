"""One processing run's output folder: a lock per session, a ``.partial`` folder renamed when complete.

While a run writes, a session's ``derivatives/`` holds::

    derivatives/.lock             the run lock (an flock on it; its text names the holder:
                                  pid, host, run, since); removed when the run ends
    derivatives/<run>.partial/    the run being written; never a result
    derivatives/<earlier run>/    complete runs, each renamed from its .partial as its last step

A run is complete, and verifiably so, only under its final name: the
rename is the last thing a run does, after its face model package is
written.  A run killed at any point (SIGKILL included) leaves its
``<run>.partial/`` and ``.lock`` (naming it) behind, and the kernel drops
the flock with the process.
The next run takes the lock, so no live writer can own a ``.partial``
folder it finds: each is stale, is named in the run's progress, and is
removed; the run then starts clean (nothing of a killed run is reused).
A second run on a session whose lock is held waits for it (``wait=True``),
or is refused with :class:`RunBusy` naming the holder: never two writers.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import socket
import time
from pathlib import Path

from skin_model.errors import ProcessingError

LOCK_FILE = ".lock"
PARTIAL_SUFFIX = ".partial"


class RunBusy(ProcessingError):
    """Another run holds the session's lock; ``holder`` is what it wrote there (pid, host, run, since)."""

    def __init__(self, message: str, holder: dict):
        super().__init__(message)
        self.holder = holder


def _holder_text(holder: dict) -> str:
    since = holder.get("since")
    when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(since)) if since else "an unknown time"
    return (f"pid {holder.get('pid', '?')} on {holder.get('host', '?')}, run {holder.get('run', '?')}, "
            f"since {when}")


def _read_holder(fd: int) -> dict:
    try:
        return json.loads(os.pread(fd, 4096, 0).decode() or "{}")
    except (OSError, ValueError):
        return {}


def stale_partials(derivatives: Path) -> list[Path]:
    """The ``.partial`` folders of ``derivatives``: a run's under way if its lock is held, else killed runs'."""
    derivatives = Path(derivatives)
    return sorted(derivatives.glob(f"*{PARTIAL_SUFFIX}")) if derivatives.is_dir() else []


def _locked(path: Path, run: str, wait: bool, progress) -> int:
    """An fd of ``path`` holding its flock.  The file is unlinked by each holder on release, so
    a lock taken on a file no longer at ``path`` is dropped and taken again on the new one."""
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _read_holder(fd)
                if not wait:
                    raise RunBusy(f"another run processes this session ({_holder_text(holder)}); this "
                                  "one did not start and wrote nothing", holder) from None
                progress(f"  waiting: another run processes this session ({_holder_text(holder)})")
                fcntl.flock(fd, fcntl.LOCK_EX)
            try:
                same = os.stat(path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
        except BaseException:
            os.close(fd)
            raise
        if same:
            return fd
        os.close(fd)


@contextlib.contextmanager
def session_lock(derivatives: Path, run: str, wait: bool = False, progress=print):
    """Hold ``derivatives/.lock`` for one run; yields the previous holder's note (a killed run's, or {}).

    A run that ends, well or badly, removes the lock file (and ``derivatives/`` when it made
    it and left it empty); a killed one leaves the file, whose note then names it.
    """
    derivatives = Path(derivatives)
    made = not derivatives.exists()
    derivatives.mkdir(parents=True, exist_ok=True)
    path = derivatives / LOCK_FILE
    try:
        fd = _locked(path, run, wait, progress)
    except BaseException:
        _drop_if_made(derivatives, made)
        raise
    try:
        previous = _read_holder(fd)
        note = {"pid": os.getpid(), "host": socket.gethostname(), "run": run, "since": time.time()}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(note).encode(), 0)
        yield previous
    finally:
        path.unlink(missing_ok=True)        # still holding the lock: no one else can own the file
        os.close(fd)                        # closing drops the flock (so does the process dying)
        _drop_if_made(derivatives, made)


def _drop_if_made(derivatives: Path, made: bool) -> None:
    if made:
        with contextlib.suppress(OSError):  # not empty: a result, or a killed run's folder, is kept
            derivatives.rmdir()


def clear_stale_partials(derivatives: Path, previous: dict, progress=print) -> list[str]:
    """Remove the ``.partial`` folders killed runs left (call it holding the lock); returns their names."""
    removed = []
    for partial in stale_partials(derivatives):
        who = f" (left by {_holder_text(previous)})" if previous.get("run") == partial.name.removesuffix(
            PARTIAL_SUFFIX) else ""
        progress(f"  {partial.name} is a run that was stopped before it finished{who}: not a result, "
                 "and nothing in it is reused; removed")
        shutil.rmtree(partial)
        removed.append(partial.name)
    return removed


def commit(partial: Path, folder: Path) -> Path:
    """Rename a finished ``partial`` to its final name ``folder``, durably: the run's last step."""
    partial, folder = Path(partial), Path(folder)
    if folder.exists():
        raise ProcessingError(f"{folder} exists already; results are never overwritten "
                              f"(this run's results are kept in {partial})")
    partial.rename(folder)
    dir_fd = os.open(folder.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)
    return folder
