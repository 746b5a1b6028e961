"""``dome process`` on a damaged session: a sentence and exit 3, the session unchanged, no ``.partial`` left.

A small simulated day (the demo's on the paper rig, at 8 LEDs, with the
sphere in the head's place and the linear sensor, a few minutes on the
2-core machine) gives a session that processes; each test damages a copy of it the way a failing disk or a
careless copy would, and runs the command a technician would.
"""

from __future__ import annotations

import json
import random
import shutil
import signal
import subprocess
import sys
import time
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


# ---- killed runs and a second run at once (issue 25)

def _dome_process(session: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "dome_host.cli", "process", str(session), "--map-size", "256"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _results(session: Path) -> list[Path]:
    return [p for p in (session / "derivatives").glob("*") if p.is_dir() and not p.name.endswith(".partial")]


def test_dome_process_killed_at_random_points_leaves_nothing_taken_for_a_result(day_session, tmp_path):
    session = _copy(day_session, tmp_path)
    earlier = set(_results(session))                           # the demo processed the day once
    t0 = time.monotonic()
    first = _dome_process(session)
    out, _ = first.communicate(timeout=1800)
    assert first.returncode == 0, out
    full_s = time.monotonic() - t0
    [complete] = set(_results(session)) - earlier
    assert (complete / "face_model" / "model.json").is_file() and (complete / "summary.json").is_file()
    rng = random.Random(25)                                    # fixed, so a failure reproduces
    for _ in range(2):
        proc = _dome_process(session)
        time.sleep(rng.uniform(0.2, 0.95) * full_s)            # somewhere in the stages
        proc.send_signal(signal.SIGKILL)
        proc.wait(60)
        for result in set(_results(session)) - earlier:        # every result of these runs is a whole run
            assert (result / "face_model" / "model.json").is_file(), result   # (the demo's own has none)
    stale = list((session / "derivatives").glob("*.partial"))
    second = _dome_process(session)
    lock = session / "derivatives" / ".lock"
    deadline = time.monotonic() + 600
    while f'"pid": {second.pid}' not in (lock.read_text() if lock.exists() else ""):
        assert time.monotonic() < deadline and second.poll() is None
        time.sleep(0.05)
    busy = _dome_process(session)                              # meanwhile: refused, naming the first
    busy_out, _ = busy.communicate(timeout=600)
    out, _ = second.communicate(timeout=1800)
    assert second.returncode == 0, out
    assert busy.returncode == 2 and f"pid {second.pid}" in busy_out and "did not start" in busy_out
    if stale:                                                  # a kill after the run's .partial was made
        assert "is a run that was stopped before it finished" in out and "started clean" in out
    assert list((session / "derivatives").glob("*.partial")) == []
    assert not (session / "derivatives" / ".lock").exists()
