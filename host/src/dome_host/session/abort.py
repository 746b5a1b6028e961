"""Stopping the capture that holds a store's lock, wherever it runs.

A capture in the daemon is asked over HTTP (``POST /api/abort``, with
``$DOME_DAEMON_TOKEN`` as its bearer token when set); a capture in a
terminal is sent SIGTERM, which it turns into a clean abort: every LED
off, stored frames kept, the session ``incomplete``.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

from dome_host.errors import HardwareError
from dome_host.store.capture_lock import read_lock

TOKEN_ENV = "DOME_DAEMON_TOKEN"


def abort_capture(store: Path, url: str | None = None) -> dict:
    """Abort the running capture; the reply says how (``via`` a daemon URL or a ``pid``) or why not."""
    lock = read_lock(store)
    url = url or (lock or {}).get("url")
    if url:
        import httpx
        token = os.environ.get(TOKEN_ENV)
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        try:
            reply = httpx.post(url.rstrip("/") + "/api/abort", headers=headers, timeout=5.0).json()
        except (httpx.HTTPError, ValueError) as exc:
            raise HardwareError(f"the daemon at {url} did not answer the abort: {exc}",
                                hint="press the dome's emergency stop if lights are still on") from exc
        return {"ok": True, "via": url, **reply}
    if lock is None:
        return {"ok": True, "aborted": False, "reason": "no capture is running"}
    os.kill(int(lock["pid"]), signal.SIGTERM)
    return {"ok": True, "aborted": True, "pid": lock["pid"]}
