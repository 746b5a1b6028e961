"""The ``dome`` command: noun, then verb.

Exit codes (a promised interface): 0 ok, 2 usage, 3 bad data or a check that
says no (doctor's NO-GO, a missing calibration), 10 and above hardware or
safety faults (see :mod:`dome_host.errors`).  Global options (``--json``,
``--store``) go before or after the noun (:mod:`dome_host.commands.options`).  Each noun lives in its own
module under :mod:`dome_host.commands` and registers its verbs; packages that
runtime code must not import (the simulators) add nouns through the
``dome.commands`` entry-point group.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import json
import os
import sys
from importlib.metadata import entry_points

from dome_host.commands.options import add_global_options, finish
from dome_host.errors import EXIT_DATA, EXIT_INTERNAL, DomeError, StoreError, Verdict
from skin_model.errors import ProcessingError

# Nouns that ship with the host, each a module with ``register(subparsers)``.
BUILTIN_NOUNS = ("bench", "calibrate", "capture", "daemon", "doctor", "edit", "export", "fiber", "firmware",
                 "process", "render", "rig", "session", "stats")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dome",
        description="facedome: face reflectance capture and modelling.",
    )
    nouns = parser.add_subparsers(dest="noun", metavar="NOUN")
    nouns.required = True
    for noun in BUILTIN_NOUNS:
        importlib.import_module(f"dome_host.commands.{noun}").register(nouns)
    for ep in sorted(entry_points(group="dome.commands"), key=lambda e: e.name):
        ep.load()(nouns)
    add_global_options(parser, top=True)
    return parser


def _save_traceback() -> str:
    import tempfile
    import traceback
    fd, path = tempfile.mkstemp(prefix="dome-error-", suffix=".txt")
    with os.fdopen(fd, "w") as fh:
        traceback.print_exc(file=fh)
    return path


def _os_error(exc: OSError) -> DomeError:
    """A file-system failure as the operator reads it: the disk full or unwritable is 14, else 3."""
    where = f" ({exc.filename})" if exc.filename else ""
    kept = "whatever was stored before is kept and nothing was overwritten"
    if exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
        return StoreError(f"the disk is full{where}: {exc.strerror}; {kept}",
                          hint="free disk space (or point --store at a larger disk), then run it again")
    if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return StoreError(f"cannot write{where}: {exc.strerror}; {kept}",
                          hint="check the folder's permissions and that its disk is mounted read-write")
    return DomeError(f"a file cannot be used{where}: {exc.strerror or exc}; {kept}",
                     hint="check the path: a folder where a file is expected, or the reverse, or a damaged file")


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on usage errors, 0 on --help
        return int(exc.code or 0)
    try:
        finish(args, " ".join(x for x in (args.noun, getattr(args, "verb", None)) if x))
        try:
            result = args.handler(args)
        except OSError as exc:    # the disk or the file system said no: say which file, and what is kept
            raise _os_error(exc) from exc
    except DomeError as err:
        print(f"dome: {err.message}", file=sys.stderr)
        if err.hint:
            print(f"  what to do: {err.hint}", file=sys.stderr)
        if args.json:
            document = err.document if isinstance(err, Verdict) else {}
            print(json.dumps({**document, "ok": False, "error": err.message, "code": err.code},
                             default=float))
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
