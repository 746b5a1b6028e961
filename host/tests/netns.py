"""Run a command in a private network namespace with 127.0.0.x addresses on loopback.

GigE Vision discovery broadcasts on every interface and the fake camera binds
the address it is given, so the camera tests run where nothing else is:
``unshare --net`` (plus ``--map-root-user`` when not root) gives a namespace
with only ``lo``; it is brought up and given one address per fake camera.
Nothing leaves the namespace and nothing from other tests can answer in it.

Processes started inside with :func:`spawn_tied` die with the process that
started them (``PR_SET_PDEATHSIG``), so a failed test leaves no fake camera
behind holding a pipe open.
"""

from __future__ import annotations

import ctypes
import functools
import os
import shutil
import signal
import socket
import struct
import subprocess
import time

PR_SET_PDEATHSIG = 1


def _unshare_prefix() -> list[str]:
    flags = ["--net"] if os.geteuid() == 0 else ["--net", "--map-root-user"]
    return ["unshare", *flags, "--"]


@functools.lru_cache(maxsize=None)
def unavailable_reason(*binaries: str) -> str | None:
    """Why a namespace test cannot run here, or None when it can."""
    for tool in ("unshare", "ip", *binaries):
        if shutil.which(tool) is None:
            return f"{tool} is not installed (Debian util-linux / iproute2 / aravis-tools)"
    probe = subprocess.run([*_unshare_prefix(), "ip", "link", "set", "lo", "up"],
                           capture_output=True, text=True, timeout=10)
    if probe.returncode != 0:
        return f"unshare --net is not permitted here: {probe.stderr.strip() or probe.returncode}"
    return None


def run_in_netns(argv: list[str], addresses: list[str], timeout_s: float,
                 env: dict | None = None) -> subprocess.CompletedProcess:
    """Run ``argv`` in a new network namespace where ``lo`` is up and holds ``addresses``."""
    setup = ["ip link set lo up"] + [f"ip addr add {a}/8 dev lo" for a in addresses]
    script = " && ".join(setup) + ' && exec "$@"'
    return subprocess.run([*_unshare_prefix(), "sh", "-c", script, "sh", *argv],
                          capture_output=True, text=True, timeout=timeout_s,
                          env={**os.environ, **(env or {})})


def _die_with_parent() -> None:
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


def spawn_tied(argv: list[str]) -> subprocess.Popen:
    """Start ``argv`` so that it is killed when this process dies; output is discarded."""
    return subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, preexec_fn=_die_with_parent)


def _bound_udp() -> set[tuple[str, int]]:
    bound = set()
    with open("/proc/net/udp") as f:
        next(f)
        for line in f:
            local = line.split()[1]
            addr_hex, port_hex = local.split(":")
            addr = socket.inet_ntoa(struct.pack("<I", int(addr_hex, 16)))
            bound.add((addr, int(port_hex, 16)))
    return bound


def wait_udp_bound(endpoints: list[tuple[str, int]], timeout_s: float) -> list[tuple[str, int]]:
    """Wait until every (address, port) is bound by some process; returns those still unbound."""
    deadline = time.monotonic() + timeout_s
    missing = list(endpoints)
    while missing and time.monotonic() < deadline:
        bound = _bound_udp()
        missing = [e for e in missing if e not in bound]
        if missing:
            time.sleep(0.01)
    return missing
