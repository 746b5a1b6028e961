"""A processing run's output folder under kills and a second run (issue 25).

A stand-in run (the real layer, :mod:`skin_model.pipeline.run_folder`, around
a writer that fills its ``.partial`` folder file by file and renames it)
runs as its own process and is killed with SIGKILL at random points; after
each kill nothing under ``derivatives/`` may pass for a result unless it is
complete, and the next run names what the killed one left, removes it and
starts clean.  Two runs at once: the second is refused naming the first, or
waits for it; never two writers.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from skin_model.pipeline.run_folder import (LOCK_FILE, RunBusy, clear_stale_partials, commit, session_lock,
                                            stale_partials)

FILES = 40               # the stand-in run writes this many files, one every STEP_S
# (a loaded CI machine starts each Python process in seconds: the timeouts below are minutes)
STEP_S = 0.01

RUN = textwrap.dedent(f"""
    import sys, time
    from pathlib import Path
    from skin_model.pipeline.run_folder import clear_stale_partials, commit, session_lock
    derivatives, name, hold_s = Path(sys.argv[1]), sys.argv[2], float(sys.argv[3])
    with session_lock(derivatives, name) as previous:
        clear_stale_partials(derivatives, previous)
        partial = derivatives / (name + ".partial")
        partial.mkdir()
        print("locked", flush=True)
        for i in range({FILES}):
            (partial / f"part{{i:03d}}").write_text("x" * 1000)
            time.sleep({STEP_S})
        time.sleep(hold_s)
        commit(partial, derivatives / name)
    print("done", flush=True)
""")


def start_run(derivatives: Path, name: str, hold_s: float = 0.0) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", RUN, str(derivatives), name, str(hold_s)],
                            stdout=subprocess.PIPE, text=True)


def results(derivatives: Path) -> list[Path]:
    """What a reader takes for results: every folder not named .partial."""
    return [p for p in derivatives.iterdir() if p.is_dir() and not p.name.endswith(".partial")]


def test_a_run_killed_at_random_points_leaves_nothing_taken_for_a_result(tmp_path):
    rng = random.Random(25)                                  # fixed, so a failure reproduces
    derivatives = tmp_path / "derivatives"
    complete = set()
    for k in range(5):
        name = f"run-{k}"
        proc = start_run(derivatives, name)
        assert proc.stdout.readline().strip() == "locked"    # the lock taken, its .partial made
        # from the first file written to past the rename: writes, rename and release all get hit
        time.sleep(rng.uniform(0.0, 1.5 * FILES * STEP_S))
        proc.send_signal(signal.SIGKILL)
        proc.wait(60)
        for folder in results(derivatives):                  # a result is a whole run, or absent
            assert len(list(folder.iterdir())) == FILES, folder
        if (derivatives / name).is_dir():
            complete.add(name)                               # the kill came after the rename
        left = stale_partials(derivatives)
        assert left in ([], [derivatives / f"{name}.partial"])
        after = start_run(derivatives, f"after-{k}")
        out, _ = after.communicate(timeout=300)
        assert after.returncode == 0
        complete.add(f"after-{k}")
        if left:                                             # named and removed, never reused
            assert f"{name}.partial is a run that was stopped" in out and "removed" in out
            assert f"run {name}" in out                      # the killed run's note names it
        assert stale_partials(derivatives) == []
        assert {p.name for p in results(derivatives)} == complete
    assert not (derivatives / LOCK_FILE).exists()            # every run that ended removed it


def test_a_second_run_is_refused_naming_the_first_or_waits_for_it(tmp_path):
    derivatives = tmp_path / "derivatives"
    first = start_run(derivatives, "run-a", hold_s=3.0)
    assert first.stdout.readline().strip() == "locked"
    with pytest.raises(RunBusy, match=f"pid {first.pid} .*run run-a") as refused:
        with session_lock(derivatives, "run-b"):
            raise AssertionError("two writers")
    assert refused.value.holder["pid"] == first.pid
    assert stale_partials(derivatives) == [derivatives / "run-a.partial"]   # the first's, untouched
    said = []
    with session_lock(derivatives, "run-b", wait=True, progress=said.append) as previous:
        assert (derivatives / "run-a").is_dir()          # it ran to its end first
        assert previous == {}                            # and left no note
    assert first.wait(30) == 0
    assert "waiting: another run processes this session" in said[0] and f"pid {first.pid}" in said[0]


def test_a_lock_of_a_session_that_had_no_derivatives_leaves_none(tmp_path):
    derivatives = tmp_path / "derivatives"
    with session_lock(derivatives, "run"):
        assert (derivatives / LOCK_FILE).exists()
        note = json.loads((derivatives / LOCK_FILE).read_text())
        assert note["pid"] == os.getpid() and note["run"] == "run"
    assert not derivatives.exists()                          # a failed run leaves the session as it was


def test_commit_never_overwrites_a_result(tmp_path):
    (tmp_path / "run").mkdir()
    (tmp_path / "run.partial").mkdir()
    with pytest.raises(ValueError, match="never overwritten"):
        commit(tmp_path / "run.partial", tmp_path / "run")
    assert (tmp_path / "run.partial").is_dir()
    assert clear_stale_partials(tmp_path, {}, progress=lambda s: None) == ["run.partial"]
