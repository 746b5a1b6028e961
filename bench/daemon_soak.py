"""A lab day on one ``dome daemon serve --sim``: memory, descriptors and threads over many captures.

    FACEDOME_FIRMWARE=$PWD/build/firmware/native/facedome-fw \\
        uv run --frozen python bench/daemon_soak.py [--captures 50] [--size-px 64] [--n-leds 10] [--json]

The daemon runs as its own process; captures go back to back through its
API, and every second one is followed by a capture aborted part way and
resumed, a second capture refused meanwhile, a WebSocket client that drops
without closing and a session validation (``dome_host.bench.daemon_soak``,
the driver the suite's ``host/tests/test_daemon_soak.py`` runs shorter).
After each capture the daemon's resident memory, open descriptors and
threads are read from ``/proc``; the summary is the least-squares growth
per capture after ``--warmup`` captures (issue 25's target: under 1 MiB).
Figures in docs/performance.md.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from dome_host.bench.daemon_soak import SoakPlan, growth, soak


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--captures", type=int, default=50)
    ap.add_argument("--size-px", type=int, default=64)
    ap.add_argument("--n-leds", type=int, default=10)
    ap.add_argument("--warmup", type=int, default=2, help="captures before the growth is fitted")
    ap.add_argument("--no-extras", action="store_true", help="captures only, no abort/resume/refusal/WebSocket")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    plan = SoakPlan(captures=args.captures, rig_options={"n_leds": args.n_leds, "size_px": args.size_px},
                    extras=not args.no_extras)
    with tempfile.TemporaryDirectory(prefix="daemon-soak-") as workdir:
        result = soak(Path(workdir), plan, progress=lambda row: print(json.dumps(row), flush=True))
    result["growth"] = growth(result["rows"], args.warmup)
    g = result["growth"]
    if args.json:
        print(json.dumps(result))
    else:
        print(f"{len(result['rows'])} captures; after {args.warmup}: {g['mib_per_capture']:+.3f} MiB a capture "
              f"(resident {g['rss_first_mib']:.1f} -> {g['rss_last_mib']:.1f} MiB, max {g['rss_max_mib']:.1f}); "
              f"descriptors {g['fds'][0]} -> {g['fds'][1]}, threads {g['threads'][0]} -> {g['threads'][1]}; "
              f"daemon exit {result['daemon_exit']}")


if __name__ == "__main__":
    main()
