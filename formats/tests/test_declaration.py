"""The declaration is the one source: the checked-in schema and the docs tables are generated from it."""

from __future__ import annotations

import json

from dome_formats import generate
from dome_formats.declare import check
from dome_formats.ledger import parse_ledger
from dome_formats.session import LEDGER_FILE, MANIFEST_FILE


def test_the_checked_in_schema_is_the_generated_one():
    on_disk = generate.SCHEMA_PATH.read_text()
    assert on_disk == generate.schema_text(), (
        "formats/schema/session.schema.json differs from the declaration: run "
        "`python3 -m uv run --frozen python -m dome_formats.generate` and commit the result")


def test_the_docs_tables_are_the_generated_ones():
    page = generate.DOCS_PATH.read_text()
    assert page == generate.docs_text(page), "docs/data-formats.md differs from the declaration: regenerate it"
    for name in ("manifest", "frame_ok", "run_start", "run_stop", "calibration_ref"):
        assert f"<!-- generated: {name} -->" in page


def _root(schema: dict, file: str) -> dict:
    return {"$ref": schema["x-files"][file]}


def test_the_checker_refuses_what_the_declaration_forbids():
    schema = generate.session_schema()
    line = _root(schema, LEDGER_FILE)
    good_stop = {"status": "stopped", "run": None, "host_time": 1.0, "exit_status": "complete", "reason": "",
                 "capture": {"frames": 2, "missing": 0, "passes": 1, "wall_s": 0.5}}
    assert check(good_stop, line, schema) == []
    assert check({**good_stop, "exit_status": "done"}, line, schema)          # not in the vocabulary
    assert check({**good_stop, "colour": 1}, line, schema)                    # an undeclared key
    assert check({k: v for k, v in good_stop.items() if k != "capture"}, line, schema)   # a required key
    assert check({**good_stop, "host_time": "noon"}, line, schema)            # the wrong type
    assert check({"status": "sideways"}, line, schema)                        # no such document
    manifest = _root(schema, MANIFEST_FILE)
    assert any("lacks 'plan'" in p for p in check({"uid": "u"}, manifest, schema))


def test_a_torn_last_line_is_not_part_of_the_ledger_and_a_damaged_whole_line_is_reported():
    ok = json.dumps({"camera": "c0", "step": 0, "status": "ok"}).encode() + b"\n"
    whole_but_unterminated = json.dumps({"camera": "c0", "step": 1, "status": "ok"}).encode()
    ledger = parse_ledger(ok + whole_but_unterminated)
    assert ledger.stored() == {("c0", 0)} and ledger.torn_bytes == len(whole_but_unterminated)
    assert ledger.bad_lines == []
    damaged = parse_ledger(ok + b"{garbage\n" + ok)
    assert damaged.bad_lines == [2] and len(damaged.entries) == 2 and damaged.torn_bytes == 0
