"""A lab day on one daemon: captures back to back over its API, and what the daemon holds after each.

``dome daemon serve`` runs as its own process on an ephemeral loopback port;
the soak starts captures through ``POST /api/capture`` one after the other
and, between them, the things a day brings: a capture aborted part way and
then resumed, a request refused (a second capture while one runs), a
WebSocket client that connects and drops without closing.  After each
capture it reads the daemon's resident memory, open descriptors and
threads from ``/proc/<pid>``.  The suite's soak test
(``host/tests/test_daemon_soak.py``) and the longer bench
(``bench/daemon_soak.py``, figures in docs/performance.md) both run this.
"""

from __future__ import annotations

import datetime as dt
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import httpx

from dome_host.catalog import Catalog
from dome_host.daemon.server import free_port


def figures(pid: int) -> dict:
    """Resident memory (MiB), open descriptors and threads of process ``pid``."""
    status = dict(line.split(":", 1) for line in Path(f"/proc/{pid}/status").read_text().splitlines()
                  if ":" in line)
    return {"rss_mib": int(status["VmRSS"].split()[0]) / 1024, "fds": len(os.listdir(f"/proc/{pid}/fd")),
            "threads": int(status["Threads"])}


@dataclass
class SoakPlan:
    captures: int = 8
    rig_options: dict = field(default_factory=lambda: {"n_leds": 10, "size_px": 48})
    frame_period_us: int = 50_000
    extras: bool = True            # abort + resume, a refused request, a dropped WebSocket between captures


class Daemon:
    """``dome daemon serve --sim`` on a free loopback port, as its own process."""

    def __init__(self, store: Path, rig_options: dict, log: Path):
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        opts = [a for k, v in rig_options.items() for a in ("--rig-opt", f"{k}={v}")]
        self._log = open(log, "a")
        self.proc = subprocess.Popen([sys.executable, "-m", "dome_host.cli", "daemon", "serve", "--store",
                                      str(store), "--port", str(self.port), "--sim", *opts],
                                     stdout=self._log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"the daemon exited: {Path(log).read_text()[-2000:]}")
            try:
                httpx.get(self.url + "/api/state", timeout=2.0)
                return
            except httpx.HTTPError:
                time.sleep(0.1)
        self.stop()
        raise RuntimeError(f"the daemon never answered on {self.url}")

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(60)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        self._log.close()
        return self.proc.returncode


def _wait_idle(client: httpx.Client, timeout_s: float = 600.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        state = client.get("/api/state").json()
        if not state["daemon"]["busy"]:
            return state
        time.sleep(0.1)
    raise RuntimeError(f"the capture did not end within {timeout_s:.0f} s: {state['capture']['phase']}")


def capture(client: httpx.Client, body: dict) -> dict:
    """One capture (or resume) through the API, to its end; the final state."""
    reply = client.post("/api/capture", json=body)
    if reply.status_code != 200:
        raise RuntimeError(f"the capture was refused: {reply.status_code} {reply.text}")
    state = _wait_idle(client)
    if state["last_error"] is not None:
        raise RuntimeError(f"the capture failed: {state['last_error']}")
    return state


def drop_websocket(port: int) -> None:
    """A WebSocket client that upgrades, reads a little and vanishes without a close frame."""
    with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
        sock.sendall(f"GET /ws/state HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                     "Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
                     "Sec-WebSocket-Version: 13\r\n\r\n".encode())
        head = sock.recv(4096)
        if b" 101 " not in head.split(b"\r\n", 1)[0]:
            raise RuntimeError(f"the WebSocket was not accepted: {head[:200]!r}")


def abort_and_resume(client: httpx.Client, body: dict) -> None:
    """A capture aborted after some frames (and a second start refused meanwhile), then resumed."""
    reply = client.post("/api/capture", json=body)
    if reply.status_code != 200:
        raise RuntimeError(f"the capture was refused: {reply.text}")
    deadline = time.monotonic() + 300
    while client.get("/api/state").json()["capture"]["frames_done"] < 4:
        if time.monotonic() > deadline:
            raise RuntimeError("the capture to abort never stored a frame")
        time.sleep(0.05)
    refused = client.post("/api/capture", json={**body, "subject": "S9998"})
    if refused.status_code != 409:
        raise RuntimeError(f"a second capture while one runs was not refused: {refused.status_code}")
    client.post("/api/abort", json={})
    state = _wait_idle(client)
    uid = state["capture"]["session"]["uid"]
    capture(client, {"resume": uid[:12]})


def soak(workdir: Path, plan: SoakPlan, progress=print) -> dict:
    """Run ``plan`` on a fresh store under ``workdir``; the daemon's figures after each capture."""
    store = Path(workdir) / "store"
    Catalog(store).add_calibration("cal-soak", dt.datetime.now(dt.timezone.utc).isoformat(), 24.0,
                                   "calibration/soak")
    daemon = Daemon(store, plan.rig_options, Path(workdir) / "daemon.log")
    rows, started = [], time.monotonic()
    try:
        with httpx.Client(base_url=daemon.url, timeout=60.0) as client:
            body = {"frame_period_us": plan.frame_period_us, "allow_stale_calibration": "soak"}
            for k in range(plan.captures):
                state = capture(client, {**body, "subject": f"S{k:04d}"})
                if plan.extras and k % 2 == 1:
                    abort_and_resume(client, {**body, "subject": f"S{5000 + k:04d}"})
                    drop_websocket(daemon.port)
                    client.get(f"/api/sessions/{state['capture']['session']['uid'][:8]}",
                               params={"validate": "true"})
                rows.append({"capture": k + 1, "frames": state["capture"]["frames_done"],
                             "t_s": round(time.monotonic() - started, 1), **figures(daemon.proc.pid)})
                progress(rows[-1])
    finally:
        code = daemon.stop()
    return {"rows": rows, "daemon_exit": code, "rig_options": plan.rig_options,
            "frame_period_us": plan.frame_period_us, "extras": plan.extras}


def growth(rows: list[dict], warmup: int) -> dict:
    """Memory per capture after ``warmup`` captures (least squares), and descriptors and threads then."""
    after = rows[warmup - 1:]
    xs = [r["capture"] for r in after]
    ys = [r["rss_mib"] for r in after]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / max(sum((x - mx) ** 2 for x in xs), 1e-12)
    return {"mib_per_capture": slope, "rss_first_mib": ys[0], "rss_last_mib": ys[-1],
            "rss_max_mib": max(ys), "fds": (after[0]["fds"], after[-1]["fds"]),
            "threads": (after[0]["threads"], after[-1]["threads"])}
