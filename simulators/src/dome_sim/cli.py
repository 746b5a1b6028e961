"""The simulators' nouns of the ``dome`` command: ``dome sim up|down|status`` and ``dome demo``.

They reach the CLI through the ``dome.commands`` entry point, so that the
host's runtime code never imports the simulators.
"""

from __future__ import annotations

from pathlib import Path


def register_demo(nouns) -> None:
    parser = nouns.add_parser("demo", help="a whole simulated day: calibrate, capture, process, report")
    parser.add_argument("--out", default="demo-output", help="output folder (default: demo-output)")
    parser.add_argument("--scale", choices=("small",), default="small",
                        help="small: a few LEDs and cameras, a sphere subject")
    parser.add_argument("--seed", type=int, default=7)
    parser.set_defaults(handler=_demo)


def _demo(args):
    from dome_sim.demo.day import DemoSettings, run_day
    report = run_day(Path(args.out), DemoSettings(seed=args.seed))
    return {"ok": True, "report": str(report)}


def register_sim(nouns) -> None:
    from dome_sim.service import add_sim_verbs
    parser = nouns.add_parser("sim", help="start, stop and inspect the simulated rig")
    add_sim_verbs(parser)
