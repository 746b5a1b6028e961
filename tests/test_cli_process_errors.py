"""``dome process`` on a damaged session: a sentence and exit 3, the session unchanged, no ``.partial`` left.

A small simulated day (the demo's on the paper rig, at 8 LEDs, with the
sphere in the head's place and the linear sensor, a few minutes on the
2-core machine) gives a session that processes; each test damages a copy of it the way a failing disk or a
careless copy would, and runs the command a technician would.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from dome_host.cli import main
from dome_host.errors import EXIT_DATA

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def day_session(tmp_path_factory) -> Path:
    from dome_sim.demo.day import DemoSettings, run_day
    out = tmp_path_factory.mktemp("day")
    run_day(out, DemoSettings(n_leds=8, scene="sphere", sensor="linear", map_size=256))
    [session] = (out / "store").glob("sub-S0001/ses-*")
    return session


def _copy(session: Path, tmp_path: Path) -> Path:
    """The session beside its calibration set (the manifest names it relative to the session)."""
    store = session.parents[1]
    shutil.copytree(store, tmp_path / "store")
    return tmp_path / "store" / session.relative_to(store)


def _derivatives(session: Path) -> list[str]:
    folder = session / "derivatives"
    return sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []


def test_a_truncated_chunk_is_named_and_no_partial_folder_is_left(day_session, tmp_path, capsys):
    session = _copy(day_session, tmp_path)
    chunks = sorted(p for p in (session / "raw.zarr" / "cam01" / "c").rglob("*") if p.is_file())
    with open(chunks[len(chunks) // 2], "r+b") as fh:
        fh.truncate(100)                                  # a copy cut short
    before = _derivatives(session)
    code = main(["process", str(session), "--json"])
    captured = capsys.readouterr()
    doc = json.loads(captured.out.strip().splitlines()[-1])
    assert code == EXIT_DATA and "cannot be processed" in doc["error"] and "nothing was written" in doc["error"]
    assert "internal error" not in captured.err
    assert _derivatives(session) == before                # no .partial of the failed run


def test_a_corrupted_ledger_line_stops_processing_with_a_sentence(day_session, tmp_path, capsys):
    session = _copy(day_session, tmp_path)
    ledger = session / "events.jsonl"
    lines = ledger.read_text().splitlines()
    lines[5] = lines[5][: len(lines[5]) // 2]             # a line damaged in the middle of the ledger
    ledger.write_text("\n".join(lines) + "\n")
    before = _derivatives(session)
    code = main(["process", str(session), "--json"])
    captured = capsys.readouterr()
    doc = json.loads(captured.out.strip().splitlines()[-1])
    assert code == EXIT_DATA and "cannot be processed" in doc["error"]
    assert "internal error" not in captured.err and _derivatives(session) == before
