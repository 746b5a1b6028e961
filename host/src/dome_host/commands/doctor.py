"""``dome doctor``: is this dome fit to capture?  Go or no-go, check by check.

The checks live in :mod:`dome_host.preflight`; this module parses and prints.
GO exits 0; NO-GO exits with the code of the first check marked NO (10
controller or clock, 11 dictionary, 12 camera, 13 safety, 14 disk, 3
calibration), and its ``--json`` document still lists every check.
"""

from __future__ import annotations

from dome_host.commands.options import add_store_argument
from dome_host.errors import Verdict
from dome_host.preflight import run_checks, verdict_code
from dome_host.rigs.providers import add_rig_arguments, parse_options, rig_spec


def register(nouns) -> None:
    parser = nouns.add_parser("doctor", help="check the controller, cameras, clock, disk and calibration")
    add_store_argument(parser)
    add_rig_arguments(parser)
    parser.add_argument("--link", help="check only the controller on this serial port (no cameras)")
    parser.set_defaults(handler=doctor)


def doctor(args) -> dict:
    checks = run_checks(args.store, rig_spec(args), parse_options(args.rig_opt), args.link)
    for c in checks:
        print(f"{'ok ' if c['ok'] else 'NO '} {c['check']:<14} {c['detail']}"
              + (f"\n     what to do: {c['hint']}" if c["hint"] else ""))
    code = verdict_code(checks)
    document = {"ok": code == 0, "go": code == 0, "checks": checks}
    if code:
        failed = next(c for c in checks if not c["ok"])
        print("NO-GO: fix the checks marked NO")
        raise Verdict(f"NO-GO: {failed['check']}: {failed['detail']}", document, hint=failed["hint"], code=code)
    print("GO: fit to capture")
    return document
