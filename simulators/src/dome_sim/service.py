"""``dome sim up|down|status``: the simulated rig as a background service.

``up`` starts the native controller firmware (pty link and pin trace) as a
detached process and records its state in ``<run-dir>/sim.json``; ``down``
stops it with everything off; ``status`` says whether it runs and where its
link is.  The cameras are in-process objects of whoever drives the rig (the
demo, the tests), fed by the trace file.

Each user has their own rigs, and each rig its own folder: the run dir is
``--run-dir``, else ``$FACEDOME_SIM_DIR``, else
``$XDG_RUNTIME_DIR/facedome-sim/<instance>``, else
``<system temp>/facedome-sim-<uid>/<instance>`` (created private to the
user); ``--instance`` names the rig (default ``default``).  ``up`` on a rig
that already runs says so and exits 0.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import tempfile
import time
from pathlib import Path

from dome_host.errors import HardwareError, UsageError
from dome_sim.controller import start_controller

RUN_DIR_ENV = "FACEDOME_SIM_DIR"
DEFAULT_INSTANCE = "default"
INSTANCE_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


def user_base_dir() -> Path:
    """This user's folder of simulated rigs (not shared with any other user of the machine)."""
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    if runtime and Path(runtime).is_dir():
        return Path(runtime) / "facedome-sim"
    return Path(tempfile.gettempdir()) / f"facedome-sim-{os.getuid()}"


def run_dir_for(run_dir: Path | None, instance: str) -> Path:
    """The folder of one rig: ``run_dir`` if given, else the per-user, per-instance default."""
    if run_dir is not None:
        return Path(run_dir)
    if os.environ.get(RUN_DIR_ENV):
        return Path(os.environ[RUN_DIR_ENV])
    if not INSTANCE_RE.fullmatch(instance):
        raise UsageError(f"--instance {instance!r} is not a rig name (letters, digits, '_', '.', '-')")
    return user_base_dir() / instance


def _private(run_dir: Path) -> Path:
    """Create ``run_dir`` (mode 0700 for the per-user base) and refuse one another user owns."""
    base = run_dir.parent
    for folder in (base, run_dir):
        folder.mkdir(mode=0o700, exist_ok=True)
        owner = folder.stat().st_uid
        if owner != os.getuid():
            raise UsageError(f"{folder} belongs to another user (uid {owner}); nothing was started",
                             hint="give --run-dir a folder of yours, or set $" + RUN_DIR_ENV)
    return run_dir


def add_sim_verbs(parser) -> None:
    parser.add_argument("--run-dir", type=Path, default=None,
                        help=f"where the rig keeps its link, trace and state (default ${RUN_DIR_ENV}, "
                             f"else {user_base_dir()}/INSTANCE)")
    parser.add_argument("--instance", default=DEFAULT_INSTANCE,
                        help=f"which of this user's simulated rigs (default {DEFAULT_INSTANCE})")
    verbs = parser.add_subparsers(dest="verb", metavar="VERB")
    verbs.required = True
    for verb, handler, text in (("up", sim_up, "start the simulated controller"),
                                ("down", sim_down, "stop it, all outputs off"),
                                ("status", sim_status, "is it running, and where")):
        sub = verbs.add_parser(verb, help=text)
        sub.add_argument("--run-dir", type=Path, default=argparse.SUPPRESS, help="as before the verb")
        sub.add_argument("--instance", default=argparse.SUPPRESS, help="as before the verb")
        sub.set_defaults(handler=handler)


def _state(run_dir: Path) -> dict | None:
    path = run_dir / "sim.json"
    return json.loads(path.read_text()) if path.exists() else None


def _alive(pid: int) -> bool:
    try:
        if os.waitpid(pid, os.WNOHANG)[0] == pid:     # our own child that has exited (reaped now)
            return False
    except ChildProcessError:
        pass                                          # another process's child: ask the kernel
    try:
        os.kill(pid, 0)
        return True
    except ProcessLookupError:
        return False


def _run_dir(args) -> Path:
    return run_dir_for(args.run_dir, args.instance)


def sim_up(args):
    run_dir = _private(_run_dir(args))
    state = _state(run_dir)
    if state and _alive(state["pid"]):
        print(f"the simulated rig already runs: pid {state['pid']}, link {state['link']} (left as it is; "
              "'dome sim down' stops it)")
        return {"running": True, "already_running": True, "run_dir": str(run_dir), **state}
    ctl = start_controller(run_dir)
    # Detach: the controller outlives this command; its stdout is no longer read.
    state = {"pid": ctl.process.pid, "link": str(ctl.link_path), "pty": ctl.pty_path,
             "trace": str(ctl.trace_path), "started": time.time()}
    (run_dir / "sim.json").write_text(json.dumps(state, indent=2))
    print(f"simulated controller up: pid {state['pid']}, link {state['link']} -> {state['pty']}")
    return {"running": True, "already_running": False, "run_dir": str(run_dir), **state}


def sim_down(args):
    run_dir = _run_dir(args)
    state = _state(run_dir)
    if not state:
        print("the simulated rig is not running")
        return {"running": False}
    if _alive(state["pid"]):
        os.kill(state["pid"], signal.SIGTERM)
        for _ in range(50):
            if not _alive(state["pid"]):
                break
            time.sleep(0.05)
        else:
            raise HardwareError(f"the simulated controller (pid {state['pid']}) did not stop",
                                hint=f"kill {state['pid']}")
    (run_dir / "sim.json").unlink()
    print("simulated rig down: all outputs off")
    return {"running": False}


def sim_status(args):
    run_dir = _run_dir(args)
    state = _state(run_dir)
    running = bool(state) and _alive(state["pid"])
    print(f"simulated rig {run_dir}: {'running, link ' + state['link'] if running else 'not running'}")
    return {"running": running, "run_dir": str(run_dir), **(state or {})}
