"""What the ``dome`` command promises a script (issue 17): one option convention, trustworthy exits.

Each test names the promise it holds the command to: global options before
or after the noun, ``$DOME_STORE`` and ``--rig-opt`` on every noun, unknown
rig options refused, NO-GO and a missing calibration not exiting 0,
read-only commands never creating a store, the pseudonym rule, a Ctrl-C
that aborts as the operator guide says, per-user simulated rigs, a daemon
that says "serving" only once it listens, and bad files or arguments ending
in a sentence and exit 2, 3 or 14, never "internal error".
"""

from __future__ import annotations

import json
import os
import resource
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dome_host.cli import main
from dome_host.errors import EXIT_DATA, EXIT_HARDWARE, EXIT_SAFETY, EXIT_STORE, EXIT_USAGE, UsageError

SIM = ["--sim", "--rig-opt", "n_leds=6", "--rig-opt", "n_cameras=2", "--rig-opt", "size_px=16",
       "--rig-opt", "noise=false"]


def dome(capsys, *argv) -> tuple[int, dict | None, str]:
    """``dome ARGV`` in this process: exit code, the last stdout line as JSON (or None), stderr."""
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    lines = captured.out.strip().splitlines()
    try:
        doc = json.loads(lines[-1]) if lines else None
    except ValueError:
        doc = None
    return code, doc, captured.err


def dome_process(argv, env=None, **kwargs) -> subprocess.Popen:
    """``dome ARGV`` as its own process (and process group, as a terminal would start it)."""
    return subprocess.Popen([sys.executable, "-m", "dome_host.cli", *map(str, argv)],
                            env={**os.environ, **(env or {})}, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, **kwargs)


# ---- one convention for every noun


@pytest.mark.parametrize("argv", [
    ["session", "list", "--json", "--store", "{store}"],
    ["--json", "--store", "{store}", "session", "list"],
    ["session", "--json", "list", "--store", "{store}"],
    ["--store", "{store}", "session", "list", "--json"],
])
def test_global_options_go_before_or_after_the_noun(tmp_path, capsys, argv):
    code, doc, _ = dome(capsys, *(a.format(store=tmp_path) for a in argv))
    assert code == 0 and doc == {"ok": True, "sessions": []}


def test_store_before_a_noun_that_has_none_is_refused(tmp_path, capsys):
    code, doc, _ = dome(capsys, "--json", "--store", tmp_path, "bench", "hdr", "--help")
    assert code == 0                     # --help wins, as argparse does
    # `dome rig check` works on a rig config, never on a store: refused in either place, in one sentence
    for argv in (["--json", "--store", tmp_path, "rig", "check", "--config", tmp_path / "rig.toml"],
                 ["rig", "check", "--config", tmp_path / "rig.toml", "--json", "--store", tmp_path]):
        code, doc, err = dome(capsys, *argv)
        assert code == EXIT_USAGE and "works on no store" in doc["error"]


def test_dome_store_is_the_default_of_every_noun(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("DOME_STORE", str(tmp_path))
    monkeypatch.chdir(tmp_path.parent)
    code, doc, _ = dome(capsys, "calibrate", "status", "--json")
    assert doc["state"] == "missing" and str(tmp_path / "calibration") in doc["reasons"][0]
    code, doc, _ = dome(capsys, "session", "list", "--json")
    assert code == 0 and doc["ok"]


def test_calibrate_spells_rig_opt_like_every_noun_and_refuses_an_unknown_option(tmp_path, capsys):
    code, doc, err = dome(capsys, "calibrate", "daily", "--json", "--store", tmp_path,
                          "--rig", "dome_sim.targets.provider:sim_rig", "--rig-opt", "bogus=1")
    assert code == EXIT_USAGE and "rejected its options" in doc["error"] and "bogus" in doc["error"]
    code, _, err = dome(capsys, "calibrate", "daily", "--store", tmp_path, "--sim", "--rig-option", "n_leds=6")
    assert code == EXIT_USAGE and "--rig-option" in err          # one spelling: the other is unknown


def test_capture_refuses_an_unknown_rig_option_before_anything_starts(tmp_path, capsys):
    code, doc, _ = dome(capsys, "capture", "run", "--json", "--store", tmp_path, "--subject", "S0001", *SIM,
                        "--rig-opt", "n_led=6", "--allow-stale-calibration", "test")
    assert code == EXIT_USAGE and "'n_led'" in doc["error"] and "nothing was started" in doc["error"]
    assert not list(tmp_path.glob("sub-*"))


# ---- exit codes a script can trust


def test_doctor_no_go_is_not_zero(tmp_path, capsys):
    code, doc, _ = dome(capsys, "doctor", "--json", "--store", tmp_path)
    assert code == EXIT_HARDWARE and doc["go"] is False and doc["ok"] is False
    assert doc["checks"][0]["check"] == "controller" and doc["code"] == EXIT_HARDWARE


def test_calibrate_status_missing_is_not_zero(tmp_path, capsys):
    code, doc, _ = dome(capsys, "calibrate", "status", "--json", "--store", tmp_path)
    assert code == EXIT_DATA and doc["state"] == "missing" and doc["ok"] is False


# ---- read-only commands never create


@pytest.mark.parametrize("argv", [["session", "list"], ["session", "show", "3f2a91c0"],
                                  ["session", "validate", "3f2a91c0"], ["calibrate", "status"],
                                  ["calibrate", "report"], ["doctor"]])
def test_read_only_commands_never_create_the_store(tmp_path, capsys, argv):
    store = tmp_path / "absent"
    code, doc, _ = dome(capsys, *argv, "--json", "--store", store)
    assert not store.exists()
    assert code == (EXIT_HARDWARE if argv == ["doctor"] else EXIT_USAGE), doc
    assert "does not exist" in (json.dumps(doc["checks"]) if argv == ["doctor"] else doc["error"])


# ---- pseudonyms


def test_the_default_pseudonym_rule(monkeypatch):
    from dome_host.pseudonym import validate_pseudonym
    monkeypatch.delenv("DOME_PSEUDONYM_PATTERN", raising=False)
    for good in ("S0042", "S1", "HC012"):
        assert validate_pseudonym(good) == good
    for bad in ("JohnSmith", "S0042Miller", "Jane Doe", "", "Müller", "s0042", "S0042-1", "ABCD1"):
        with pytest.raises(UsageError, match="pseudonymous"):
            validate_pseudonym(bad)


def test_the_lab_sets_its_own_pseudonym_format(monkeypatch):
    from dome_host.pseudonym import validate_pseudonym
    monkeypatch.setenv("DOME_PSEUDONYM_PATTERN", r"LAB[0-9]{4}")
    assert validate_pseudonym("LAB0007") == "LAB0007"
    with pytest.raises(UsageError, match="LAB"):
        validate_pseudonym("S0042")
    monkeypatch.setenv("DOME_PSEUDONYM_PATTERN", r"[A-Za-z]+[0-9]*")
    with pytest.raises(UsageError, match="looks like a name"):   # a lax pattern still never takes a name
        validate_pseudonym("JohnSmith")


def test_capture_refuses_a_name_for_a_subject_before_the_rig_opens(tmp_path, capsys):
    code, doc, _ = dome(capsys, "capture", "run", "--json", "--store", tmp_path, "--subject", "JohnSmith",
                        *SIM, "--allow-stale-calibration", "test")
    assert code == EXIT_USAGE and "looks like a name" in doc["error"]
    assert not list(tmp_path.glob("sub-*"))


# ---- Ctrl-C at the terminal


@pytest.mark.slow
def test_ctrl_c_at_the_terminal_aborts_the_capture_and_keeps_its_frames(tmp_path):
    store = tmp_path / "store"
    # 24 LEDs x 2 exposures at 100 ms slots: ~5 s of sequence, time to press Ctrl-C mid-way.
    proc = dome_process(["capture", "run", "--json", "--store", store, "--subject", "S0001", "--sim",
                         "--rig-opt", "n_leds=24", "--rig-opt", "n_cameras=2", "--rig-opt", "size_px=16",
                         "--rig-opt", "noise=false", "--rig-opt", f"workdir={tmp_path / 'rig'}",
                         "--frame-period-us", 100_000, "--allow-stale-calibration", "test"])
    deadline = time.monotonic() + 120
    ledger = None
    while time.monotonic() < deadline and proc.poll() is None:
        found = list(store.glob("sub-S0001/ses-*/events.jsonl"))
        if found and len(found[0].read_text().splitlines()) >= 4:
            ledger = found[0]
            break
        time.sleep(0.05)
    assert ledger is not None, proc.communicate()
    os.killpg(proc.pid, signal.SIGINT)     # what the terminal does on Ctrl-C: the whole foreground group
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == EXIT_SAFETY, err        # the operator guide: aborted is 13, not a hardware fault
    assert "aborted" in err and "hardware" not in err.lower()
    doc = json.loads(out.strip().splitlines()[-1])
    assert doc["code"] == EXIT_SAFETY and "stored frames" in doc["error"]
    from dome_host.session.validate import validate_session
    report = validate_session(ledger.parent)
    manifest_status = json.loads(subprocess.run(
        [sys.executable, "-m", "dome_host.cli", "--json", "session", "show", "--store", store,
         report["uid"][:8]], capture_output=True, text=True).stdout.splitlines()[-1])["manifest"]["status"]
    assert manifest_status == "incomplete"
    assert 0 < report["stored"] < report["expected"] and report["corrupt"] == report["duplicated"] == 0


# ---- the simulated rig per user and per instance


def test_the_sim_rig_folder_is_per_user_and_per_instance(tmp_path, capsys, monkeypatch):
    import tempfile
    monkeypatch.delenv("FACEDOME_SIM_DIR", raising=False)
    monkeypatch.delenv("XDG_RUNTIME_DIR", raising=False)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    code, doc, _ = dome(capsys, "sim", "status", "--json")
    assert code == 0 and doc["running"] is False
    assert Path(doc["run_dir"]) == tmp_path / f"facedome-sim-{os.getuid()}" / "default"
    code, doc, _ = dome(capsys, "sim", "--instance", "bench2", "status", "--json")
    assert Path(doc["run_dir"]).name == "bench2"
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path / "run"))
    (tmp_path / "run").mkdir()
    code, doc, _ = dome(capsys, "sim", "status", "--instance", "b", "--json")
    assert Path(doc["run_dir"]) == tmp_path / "run" / "facedome-sim" / "b"


def test_sim_up_when_it_already_runs_says_so_and_exits_cleanly(tmp_path, capsys):
    run_dir = tmp_path / "rig"
    try:
        code, first, _ = dome(capsys, "sim", "--run-dir", run_dir, "up", "--json")
        assert code == 0 and first["running"] and not first["already_running"]
        code, second, _ = dome(capsys, "sim", "up", "--run-dir", run_dir, "--json")
        assert code == 0 and second["already_running"] and second["pid"] == first["pid"]
    finally:
        code, doc, _ = dome(capsys, "sim", "down", "--run-dir", run_dir, "--json")
    assert code == 0 and doc["running"] is False


# ---- the daemon


def test_the_daemon_fails_clearly_on_a_busy_port_and_never_says_serving(tmp_path):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        proc = dome_process(["daemon", "serve", "--json", "--store", tmp_path, "--port", port])
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == EXIT_USAGE, (out, err)
    assert "serving" not in out and f"cannot listen on 127.0.0.1:{port}" in err
    assert "internal error" not in err


# ---- bad files and bad arguments: a sentence, exit 2, 3 or 14, never "internal error"


def _limit_file_size():
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)       # EFBIG instead of a kill, as ENOSPC would be
    resource.setrlimit(resource.RLIMIT_FSIZE, (16, 16))     # tempfile's 4-byte probe still fits


def test_a_full_disk_at_session_creation_is_a_store_error(tmp_path, capsys):
    from dome_sim.controller import start_controller
    store = tmp_path / "store"
    store.mkdir()
    assert dome(capsys, "session", "list", "--store", store)[0] == 0      # the catalog exists already
    # The controller runs outside the limit (it must write its pin trace); the capture joins it, and
    # every file the capture grows past 16 bytes fails as on a full disk.
    ctl = start_controller(tmp_path / "rig")
    try:
        proc = dome_process(["capture", "run", "--json", "--store", store, "--subject", "S0001",
                             "--rig", "test_session_cli_rigs:attached_rig", "--rig-opt", f"link={ctl.link_path}",
                             "--rig-opt", f"trace={ctl.trace_path}", "--rig-opt", "n_leds=6",
                             "--rig-opt", "n_cameras=2", "--rig-opt", "noise=false",
                             "--allow-stale-calibration", "test"],
                            env={"PYTHONPATH": str(Path(__file__).resolve().parent)},
                            preexec_fn=_limit_file_size)
        out, err = proc.communicate(timeout=120)
    finally:
        ctl.stop()
    assert proc.returncode == EXIT_STORE, err
    assert "internal error" not in err and "disk is full" in err and "kept" in err


def test_an_unwritable_calibration_store_is_found_before_any_step_runs(tmp_path, capsys):
    (tmp_path / "calibration").write_text("a file where the calibration folder belongs")
    t0 = time.monotonic()
    code, doc, err = dome(capsys, "calibrate", "daily", "--json", "--store", tmp_path,
                          "--rig", "dome_sim.targets.provider:sim_rig", "--rig-opt", "n_leds=6")
    assert code == EXIT_STORE and "nothing was calibrated" in doc["error"]
    assert "[PASS]" not in err and time.monotonic() - t0 < 30     # no step ran (a daily run takes minutes)


def test_a_uid_where_a_folder_is_expected_says_so(tmp_path, capsys):
    code, doc, _ = dome(capsys, "process", "--json", "3f2a91c0")
    assert code == EXIT_USAGE and "is not a session folder" in doc["error"]
    code, doc, _ = dome(capsys, "fiber", "measure", "--json", "--site", "cheek", "--session", "3f2a91c0", "--sim")
    assert code == EXIT_USAGE and "is not a session folder" in doc["error"]


@pytest.mark.slow
def test_a_corrupted_ledger_line_is_named_and_nothing_is_reshot(tmp_path, capsys):
    code, doc, _ = dome(capsys, "capture", "run", "--json", "--store", tmp_path, "--subject", "S0001", *SIM,
                        "--allow-stale-calibration", "test")
    assert code == 0
    ledger = Path(doc["session"]) / "events.jsonl"
    lines = ledger.read_text().splitlines()
    lines[2] = lines[2][:20] + "#"                     # a line damaged in the middle, not a torn tail
    ledger.write_text("\n".join(lines) + "\n")
    before = ledger.read_bytes()
    for verb, extra in (("show", []), ("resume", SIM)):
        code, reply, err = dome(capsys, "session", verb, "--json", "--store", tmp_path, doc["uid"][:8], *extra)
        assert code == EXIT_DATA and "damaged line" in reply["error"] and "internal error" not in err
    assert ledger.read_bytes() == before
