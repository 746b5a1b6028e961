"""``dome sim up|down|status``: the simulated rig as a background service.

``up`` starts the native controller firmware (pty link and pin trace) as a
detached process and records its state in ``<run-dir>/sim.json``; ``down``
stops it with everything off; ``status`` says whether it runs and where its
link is.  The cameras are in-process objects of whoever drives the rig (the
demo, the tests), fed by the trace file.
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

from dome_host.errors import HardwareError, UsageError
from dome_sim.controller import start_controller

DEFAULT_RUN_DIR = Path(os.environ.get("FACEDOME_SIM_DIR", "/tmp/facedome-sim"))


def add_sim_verbs(parser) -> None:
    parser.add_argument("--run-dir", type=Path, default=DEFAULT_RUN_DIR,
                        help=f"where the rig keeps its link, trace and state (default {DEFAULT_RUN_DIR})")
    verbs = parser.add_subparsers(dest="verb", metavar="VERB")
    verbs.required = True
    verbs.add_parser("up", help="start the simulated controller").set_defaults(handler=sim_up)
    verbs.add_parser("down", help="stop it, all outputs off").set_defaults(handler=sim_down)
    verbs.add_parser("status", help="is it running, and where").set_defaults(handler=sim_status)


def _state(run_dir: Path) -> dict | None:
    path = run_dir / "sim.json"
    return json.loads(path.read_text()) if path.exists() else None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
        return True
    except ProcessLookupError:
        return False


def sim_up(args):
    run_dir = args.run_dir
    state = _state(run_dir)
    if state and _alive(state["pid"]):
        raise UsageError(f"the simulated rig already runs (pid {state['pid']}, link {state['link']})",
                         hint="'dome sim down' first to restart it")
    ctl = start_controller(run_dir)
    # Detach: the controller outlives this command; its stdout is no longer read.
    state = {"pid": ctl.process.pid, "link": str(ctl.link_path), "pty": ctl.pty_path,
             "trace": str(ctl.trace_path), "started": time.time()}
    (run_dir / "sim.json").write_text(json.dumps(state, indent=2))
    print(f"simulated controller up: pid {state['pid']}, link {state['link']} -> {state['pty']}")
    return state


def sim_down(args):
    state = _state(args.run_dir)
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
    (args.run_dir / "sim.json").unlink()
    print("simulated rig down: all outputs off")
    return {"running": False}


def sim_status(args):
    state = _state(args.run_dir)
    running = bool(state) and _alive(state["pid"])
    print(f"simulated rig: {'running, link ' + state['link'] if running else 'not running'}")
    return {"running": running, **(state or {})}
