"""The options every noun of the ``dome`` command shares, declared once.

Global options (``--json``, ``--store``) are accepted before the noun and
after it (``dome --json bench ingest`` and ``dome bench ingest --json`` are
the same command): every parser of the tree, the top one, each noun's and
each verb's, declares them with the default ``SUPPRESS``, so a value given at
one level is never reset by another, and :func:`finish` fills in the defaults
once parsing is done.  The store is ``--store``, else ``$DOME_STORE``, else
``./store``, for every noun that works on one; a verb that works on none
refuses ``--store`` with the same sentence wherever it stands.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

from dome_host.errors import StoreError, UsageError

STORE_ENV = "DOME_STORE"
STORE_FALLBACK = "store"
STORE_HELP = f"the session store (default ${STORE_ENV}, else ./{STORE_FALLBACK}); also accepted before the noun"
JSON_HELP = "machine-readable output: one JSON document on the last line (before or after the noun)"


def add_store_argument(parser: argparse.ArgumentParser) -> None:
    """``--store DIR`` on a verb that works on a store."""
    parser.add_argument("--store", type=Path, default=argparse.SUPPRESS, help=STORE_HELP)
    parser.set_defaults(takes_store=True)


def _declares(parser: argparse.ArgumentParser, option: str) -> bool:
    return any(option in a.option_strings for a in parser._actions)


def add_global_options(parser: argparse.ArgumentParser, top: bool = False) -> None:
    """``--json`` and ``--store`` on ``parser`` and every parser below it, the noun's and the verb's.

    Every parser of the tree parses both, so a global option is never an
    "unrecognized argument" in one place and a sentence in the other: a verb
    that works on no store refuses ``--store`` in :func:`finish`, wherever it
    was given.
    """
    if top:
        parser.add_argument("--json", action="store_true", default=False, help=JSON_HELP)
    elif not _declares(parser, "--json"):
        parser.add_argument("--json", action="store_true", default=argparse.SUPPRESS, help=JSON_HELP)
    if not _declares(parser, "--store"):
        parser.add_argument("--store", type=Path, default=argparse.SUPPRESS, help=STORE_HELP)
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):
                add_global_options(sub)


def default_store() -> Path:
    return Path(os.environ.get(STORE_ENV) or STORE_FALLBACK)


def finish(args: argparse.Namespace, command: str) -> argparse.Namespace:
    """Defaults of the global options; a ``--store`` given to a noun that has no store is refused."""
    if getattr(args, "takes_store", False):
        if getattr(args, "store", None) is None:
            args.store = default_store()
    elif hasattr(args, "store"):
        raise UsageError(f"`dome {command}` works on no store, so --store means nothing to it",
                         hint="leave --store out, or see `dome " + command + " --help`")
    return args


def existing_store(store: Path) -> Path:
    """``store`` for a command that only reads it: refused, and never created, when it is absent."""
    store = Path(store)
    if not store.is_dir():
        what = "is not a folder" if store.exists() else "does not exist"
        raise UsageError(f"the store {store} {what}; nothing was created",
                         hint=f"give the store with --store DIR or ${STORE_ENV}")
    return store


def writable_folder(folder: Path, kept: str) -> Path:
    """``folder`` created if need be and shown writable before any work goes into it.

    ``kept`` says, for the error, what the refusal leaves as it was.
    """
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".write-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise StoreError(f"cannot write to {folder}: {exc.strerror or exc}; {kept}",
                         hint="point --store (or $DOME_STORE) at a folder you can write, "
                              "or fix its permissions or free space") from exc
    return folder
