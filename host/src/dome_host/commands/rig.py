"""``dome rig check``: is the lab rig described by a config file all there?

One line per device, ok or what to do, like ``dome doctor``; exit 0 only when
every check is ok (2 when the file itself is wrong, 10 when a device is).
The probes are in :mod:`dome_host.rigs.check`.
"""

from __future__ import annotations

from pathlib import Path

from dome_host.errors import HardwareError, UsageError
from dome_host.rigs.check import check_rig_config


def register(nouns) -> None:
    parser = nouns.add_parser("rig", help="check the lab's hardware rig against its config file")
    verbs = parser.add_subparsers(dest="verb", metavar="VERB")
    verbs.required = True
    check = verbs.add_parser("check", help="validate the rig config and probe every device it names")
    check.add_argument("--config", type=Path, required=True, metavar="FILE",
                       help="the rig config (template in docs/hardware-backends.md)")
    check.set_defaults(handler=rig_check)


def rig_check(args) -> dict:
    checks, cfg = check_rig_config(args.config)
    for c in checks:
        print(c.line())
    failed = [c for c in checks if not c.ok]
    if cfg is None:
        raise UsageError(f"the rig config {args.config} is not valid; no device was probed",
                         hint=checks[0].hint)
    if failed:
        raise HardwareError(f"rig check: {len(failed)} of {len(checks)} checks failed "
                            f"({', '.join(c.name for c in failed)})",
                            hint="fix the checks marked NO, then run dome rig check again")
    print(f"rig {cfg.name!r} ready: {len(checks)} checks ok")
    return {"ok": True, "checks": [c.to_json() for c in checks]}
