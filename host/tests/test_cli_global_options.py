"""``--store`` and ``--json`` go before the noun, between noun and verb, or after the verb, for
every verb the ``dome`` parser has (issue 25), walked from the parser itself, not from a list.

For each verb the smallest command line the parser accepts is made from its
own required arguments; the global options are put in each place, and the
parsed command must be the same, and so must what :func:`finish` makes of it:
the store given, or, for a verb that works on no store, the same refusal.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from dome_host.cli import build_parser, main
from dome_host.commands.options import finish
from dome_host.errors import EXIT_USAGE, UsageError

PARSER = build_parser()


def _subparsers(parser: argparse.ArgumentParser):
    return [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]


def verbs(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    """(path, parser) of every leaf of the parser tree: each noun's every verb, or the noun itself."""
    subs = _subparsers(parser)
    if not subs:
        yield path, parser
        return
    for action in subs:
        seen = set()
        for name, sub in action.choices.items():
            if id(sub) not in seen:                      # an alias names the same parser again
                seen.add(id(sub))
                yield from verbs(sub, path + (name,))


def _values(action: argparse.Action) -> list[str]:
    if action.nargs == 0:
        return []
    one = str(next(iter(action.choices))) if action.choices else ("1" if action.type in (int, float) else "x")
    return [one] * (action.nargs if isinstance(action.nargs, int) else 1)


def required_arguments(parser: argparse.ArgumentParser) -> list[str]:
    """The least a command line of ``parser`` must hold: its positionals and required options."""
    argv = []
    for action in parser._actions:
        if action.option_strings and action.required:
            argv += [action.option_strings[0], *_values(action)]
    for group in parser._mutually_exclusive_groups:
        if group.required:
            first = group._group_actions[0]
            argv += [first.option_strings[0], *_values(first)]
    for action in parser._actions:
        if not action.option_strings and action.nargs not in ("?", "*") and not isinstance(
                action, argparse._SubParsersAction):
            argv += _values(action)
    return argv


LEAVES = sorted(verbs(PARSER), key=lambda leaf: leaf[0])
IDS = [" ".join(path) for path, _ in LEAVES]


def placements(path: tuple[str, ...], rest: list[str], store: str) -> list[list[str]]:
    options = ["--store", store, "--json"]
    return [[*options, *path, *rest],                          # before the noun
            [path[0], *options, *path[1:], *rest],             # after the noun, before the verb
            [*path, *rest, *options],                          # after the verb and its arguments
            [*path, "--json", *rest, "--store", store]]        # one here, one there


def outcome(argv: list[str]) -> tuple:
    args = PARSER.parse_args(argv)
    command = " ".join(x for x in (args.noun, getattr(args, "verb", None)) if x)
    try:
        finish(args, command)
    except UsageError as err:
        return "refused", err.message
    parsed = {k: v for k, v in vars(args).items() if k != "handler"}
    return "parsed", parsed, getattr(args.handler, "__qualname__", None)


def test_the_walk_finds_the_nouns_and_their_verbs():
    nouns = {path[0] for path, _ in LEAVES}
    assert {"capture", "process", "session", "fiber", "calibrate", "daemon", "bench"} <= nouns
    assert len(LEAVES) >= 25 and ("fiber", "measure") in [p for p, _ in LEAVES]


@pytest.mark.parametrize("path,parser", LEAVES, ids=IDS)
def test_global_options_mean_the_same_in_every_place(path, parser, tmp_path):
    rest = required_arguments(parser)
    results = [outcome(argv) for argv in placements(path, rest, str(tmp_path))]
    assert all(r == results[0] for r in results), (path, results)
    if results[0][0] == "parsed":
        assert results[0][1]["store"] == tmp_path and results[0][1]["json"] is True
    else:
        assert "works on no store" in results[0][1]


def test_fiber_measure_takes_the_store_after_the_verb_and_finds_a_uid_in_it(tmp_path, capsys):
    from dome_host.catalog import Catalog
    store = tmp_path / "store"
    folder = store / "sub-S0001" / "ses-x"
    folder.mkdir(parents=True)
    manifest = {"uid": "3f2a91c0" + "0" * 24, "subject": "S0001", "time": "2026-12-22T00:00:00+00:00",
                "status": "complete", "calibration": {}}
    (folder / "session.json").write_text(json.dumps(manifest))
    Catalog(store).add_session(manifest, folder)
    uid = manifest["uid"]
    code = main(["fiber", "measure", "--json", "--site", "cheek", "--session", uid[:8], "--sim",
                 "--store", str(store)])
    err = capsys.readouterr().err
    # the uid was found in the store: the refusal is about that session's calibration, not the options
    assert code == EXIT_USAGE and "unrecognized" not in err and "names no calibration set" in err, err
