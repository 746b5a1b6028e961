"""Starting and stopping the native controller firmware, the simulated rig's MCU.

The native port is the real firmware core built as a POSIX process: it serves
the host protocol on a pseudo-terminal and writes its pin changes to a trace
file.  This module only launches it and reads back where the pty is.

A real controller is a microcontroller of its own; the native one shares the
host's cores with the simulated cameras and whatever else runs.  Its safety
deadlines are wall-clock deadlines (an LED lit 250 ms is cut and the
controller latches ``led_on_time``, however late its main loop was), so a
host so loaded that the process waits a quarter of a second for a core
stops the capture, honestly.  Where the operating system allows it, the
process is started at a raised scheduling priority (``CONTROLLER_NICE``),
as a stand-in for the MCU's own core; where it does not (an unprivileged
user cannot lower a nice value) it runs at the host's priority and the
latch does what it must.
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

from dome_host.errors import HardwareError

CONTROLLER_NICE = -10          # the native controller's nice value, where the OS lets us raise it
DEFAULT_BINARY = Path(__file__).resolve().parents[3] / "build" / "firmware" / "native" / "facedome-fw"


def firmware_binary() -> Path:
    """The native firmware: ``$FACEDOME_FIRMWARE`` or the Makefile's build path."""
    path = Path(os.environ.get("FACEDOME_FIRMWARE", DEFAULT_BINARY))
    if not path.is_file() or not os.access(path, os.X_OK):
        raise HardwareError(f"the native controller firmware is not built (looked for {path})",
                            hint="run 'make firmware' (or 'make demo', which builds it)")
    return path


@dataclass
class ControllerProcess:
    process: subprocess.Popen
    pty_path: str
    link_path: Path
    trace_path: Path

    def alive(self) -> bool:
        return self.process.poll() is None

    def stop(self, timeout_s: float = 3.0) -> None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        for pipe in (self.process.stdout, self.process.stderr):   # closed now, not when collected:
            if pipe is not None:                                    # a daemon opens a rig per capture
                pipe.close()


def start_controller(workdir: Path, extra_args: tuple[str, ...] = (), timeout_s: float = 5.0) -> ControllerProcess:
    """Launch the native firmware with its link pty and pin trace under ``workdir``."""
    binary = firmware_binary()
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    link, trace = workdir / "mcu-link", workdir / "pin-trace.txt"
    for stale in (link, trace):
        if stale.is_symlink() or stale.exists():
            stale.unlink()
    # Its own session and process group: a Ctrl-C at the terminal reaches the host, which aborts
    # the capture cleanly and then stops the controller; it never kills the controller first.
    proc = subprocess.Popen([str(binary), "--link", str(link), "--trace", str(trace), *extra_args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    _raise_priority(proc.pid)
    deadline = time.monotonic() + timeout_s
    pty_path = None
    while time.monotonic() < deadline and pty_path is None:
        if proc.poll() is not None:
            err = proc.stderr.read().strip()
            raise HardwareError(f"the native controller exited at start (code {proc.returncode}): {err}",
                                hint="rebuild it with 'make firmware'")
        ready, _, _ = select.select([proc.stdout], [], [], 0.1)
        if ready:
            line = proc.stdout.readline().strip()
            if line.startswith("link:"):
                pty_path = line.split(":", 1)[1].strip()
    if pty_path is None:
        proc.kill()
        raise HardwareError("the native controller never said where its link is",
                            hint=f"run {binary} --link /tmp/x by hand to see what it prints")
    return ControllerProcess(proc, pty_path, link, trace)


def _raise_priority(pid: int) -> bool:
    """Give the controller process ``CONTROLLER_NICE``; False (and nothing changed) where not allowed."""
    try:
        os.setpriority(os.PRIO_PROCESS, pid, CONTROLLER_NICE)
        return True
    except (PermissionError, OSError):
        return False
