"""The ``dome`` command: noun, then verb.

Exit codes (a promised interface): 0 ok, 2 usage, 10 and above hardware or
safety faults (see :mod:`dome_host.errors`).  Each noun lives in its own
module under :mod:`dome_host.commands` and registers its verbs; packages that
runtime code must not import (the simulators) add nouns through the
``dome.commands`` entry-point group.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
from importlib.metadata import entry_points

from dome_host.errors import EXIT_DATA, EXIT_INTERNAL, DomeError
from skin_model.errors import ProcessingError

# Nouns that ship with the host, each a module with ``register(subparsers)``.
BUILTIN_NOUNS = ("bench", "calibrate", "capture", "daemon", "doctor", "fiber", "firmware", "process", "rig", "session")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dome",
        description="facedome: face reflectance capture and modelling.",
    )
    parser.add_argument("--json", action="store_true",
                        help="machine-readable output (one JSON object on the last line)")
    nouns = parser.add_subparsers(dest="noun", metavar="NOUN")
    nouns.required = True
    for noun in BUILTIN_NOUNS:
        importlib.import_module(f"dome_host.commands.{noun}").register(nouns)
    for ep in sorted(entry_points(group="dome.commands"), key=lambda e: e.name):
        ep.load()(nouns)
    return parser


def _save_traceback() -> str:
    import tempfile
    import traceback
    fd, path = tempfile.mkstemp(prefix="dome-error-", suffix=".txt")
    with os.fdopen(fd, "w") as fh:
        traceback.print_exc(file=fh)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on usage errors, 0 on --help
        return int(exc.code or 0)
    try:
        result = args.handler(args)
    except DomeError as err:
        print(f"dome: {err.message}", file=sys.stderr)
        if err.hint:
            print(f"  what to do: {err.hint}", file=sys.stderr)
        if args.json:
            print(json.dumps({"ok": False, "error": err.message, "code": err.code}))
        return err.code
    except ProcessingError as err:
        print(f"dome: {err}", file=sys.stderr)
        print("  nothing was written; earlier results are kept", file=sys.stderr)
        if args.json:
            print(json.dumps({"ok": False, "error": str(err), "code": EXIT_DATA}))
        return EXIT_DATA
    except KeyboardInterrupt:
        print("dome: interrupted; what was already stored is kept", file=sys.stderr)
        return 130
    except Exception as exc:      # a bug, not an operator error: keep the evidence, say where
        log = _save_traceback()
        print(f"dome: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        print(f"  the full traceback is in {log}; please file it with the session folder",
              file=sys.stderr)
        return EXIT_INTERNAL
    if args.json and result is not None:
        print(json.dumps(result, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
