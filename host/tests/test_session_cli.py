"""The ``dome`` verbs of the host's session side: capture, session, doctor, daemon, bench ingest.

Each runs through ``dome_host.cli.main`` as a technician's shell would, with
``--json``: the last line of stdout is the handler's JSON document and the
exit code is the one errors.py promises.
"""

from __future__ import annotations

import datetime as dt
import json
import sys
from pathlib import Path

import pytest

from dome_host.catalog import Catalog
from dome_host.cli import main
from dome_host.errors import EXIT_DATA, EXIT_USAGE

sys.path.insert(0, str(Path(__file__).resolve().parent))

RIG = ["--rig", "test_session_cli_rigs:sim_rig", "--rig-opt", "n_leds=6", "--rig-opt", "n_cameras=2",
       "--rig-opt", "noise=false"]


def dome(capsys, *argv) -> tuple[int, dict]:
    code = main(["--json", *map(str, argv)])
    out = capsys.readouterr().out.strip().splitlines()
    return code, json.loads(out[-1])


def stale_store(path: Path) -> Path:
    old = (dt.datetime.now(dt.timezone.utc) - dt.timedelta(hours=30)).isoformat()
    Catalog(path).add_calibration("cal-old", old, 24.0, "calibration/old")
    return path


@pytest.mark.slow
def test_capture_refuses_a_stale_calibration_and_records_an_override(tmp_path, capsys):
    store = stale_store(tmp_path)
    code, doc = dome(capsys, "capture", "run", "--store", store, "--subject", "S0010", *RIG)
    assert code == EXIT_DATA and "validity window" in doc["error"]
    assert not list(store.glob("sub-*"))                          # nothing was captured
    code, doc = dome(capsys, "capture", "run", "--store", store, "--subject", "S0010", *RIG,
                     "--frame-period-us", 50000, "--allow-stale-calibration", "target being recoated",
                     "--condition", "cold", "--age", 34, "--gender", "f", "--skin-type", "III")
    assert code == 0 and doc["status"] == "complete" and doc["frames"] == 24
    manifest = json.loads((Path(doc["session"]) / "session.json").read_text())
    assert manifest["calibration"]["override"]["reason"] == "target being recoated"
    assert manifest["subject_at_capture"] == {"condition": "cold", "age_years": 34, "gender": "F",
                                              "skin_type": 3}
    code, listing = dome(capsys, "session", "list", "--store", store)
    assert code == 0
    [row] = listing["sessions"]
    assert row["calibration_override"]["reason"] == "target being recoated"
    code, shown = dome(capsys, "session", "show", "--store", store, row["uid"][:8])
    assert code == 0 and shown["missing"] == 0
    code, report = dome(capsys, "session", "validate", "--store", store, row["uid"][:8])
    assert code == 0 and report["ok"] and report["stored"] == 24


@pytest.mark.slow
def test_the_fast_preset_captures_every_fourth_led_at_one_exposure(tmp_path, capsys):
    """``--preset fast``: the capture knobs of skin_model.pipeline.presets (38 of 150 LEDs, one 24 ms
    exposure), on a rig of 8 LEDs: LEDs 0 and 4, one exposure, 2 cameras -> 4 frames."""
    Catalog(tmp_path).add_calibration("cal", dt.datetime.now(dt.timezone.utc).isoformat(), 24.0, "calibration/x")
    rig = ["--rig", "test_session_cli_rigs:sim_rig", "--rig-opt", "n_leds=8", "--rig-opt", "n_cameras=2",
           "--rig-opt", "noise=false"]
    code, doc = dome(capsys, "capture", "run", "--store", tmp_path, "--subject", "S0011", *rig,
                     "--frame-period-us", 50000, "--preset", "fast")
    assert code == 0 and doc["status"] == "complete" and doc["frames"] == 4, doc
    manifest = json.loads((Path(doc["session"]) / "session.json").read_text())
    assert manifest["plan"]["leds"] == [0, 4] and manifest["plan"]["exposures_us"] == [24000]


@pytest.mark.parametrize("flag, value, said", [("--condition", "wet", "condition 'wet'"),
                                               ("--age", "thirty", "--age 'thirty'"),
                                               ("--age", "200", "age 200"),
                                               ("--gender", "x", "gender 'x'"),
                                               ("--skin-type", "VII", "skin type 'VII'")])
def test_capture_refuses_a_bad_subject_fact_before_anything_is_captured(tmp_path, capsys, flag, value,
                                                                        said):
    code = main(["--json", "capture", "run", "--store", str(tmp_path), "--subject", "S0010", *RIG,
                 flag, value])
    out, err = capsys.readouterr()
    assert code == EXIT_USAGE and said in json.loads(out.strip().splitlines()[-1])["error"], out
    assert "nothing was captured" in err
    assert not list(tmp_path.glob("sub-*"))


@pytest.mark.slow
def test_validate_names_missing_duplicated_and_corrupt_frames_and_resume_fills_the_gap(tmp_path, capsys):
    store = stale_store(tmp_path)
    code, doc = dome(capsys, "capture", "run", "--store", store, "--subject", "S0011", *RIG,
                     "--frame-period-us", 50000, "--allow-stale-calibration", "test")
    assert code == 0
    session = Path(doc["session"])
    lines = (session / "events.jsonl").read_text().splitlines()
    ok = [i for i, line in enumerate(lines) if json.loads(line)["status"] == "ok"]
    lines.append(lines[ok[0]])                                    # a duplicated frame
    del lines[ok[1]]                                              # a missing frame
    (session / "events.jsonl").write_text("\n".join(lines) + "\n")
    third = json.loads(lines[ok[2]])
    chunk = session / "raw.zarr" / third["camera"] / "c" / str(third["step"]) / "0" / "0" / "0"
    data = bytearray(chunk.read_bytes())
    data[0] ^= 0x01                                               # a corrupt frame: one bit flipped
    chunk.write_bytes(bytes(data))
    code, err = dome(capsys, "session", "validate", "--store", store, str(session))
    assert code == EXIT_DATA and "not complete and consistent" in err["error"]
    from dome_host.session.validate import validate_session
    report = validate_session(session)
    assert (report["missing"], report["duplicated"], report["corrupt"]) == (1, 1, 1)
    assert any("CRC-32" in p for p in report["problems"])
    code, resumed = dome(capsys, "session", "resume", "--store", store, doc["uid"][:8], *RIG)
    assert code == 0 and resumed["frames"] == 24
    assert validate_session(session)["missing"] == 0


@pytest.mark.slow
def test_doctor_reports_go_no_go_check_by_check(tmp_path, capsys):
    code, doc = dome(capsys, "doctor", "--store", tmp_path, *RIG)
    checks = {c["check"]: c for c in doc["checks"]}
    assert checks["controller"]["ok"] and checks["dictionary"]["ok"] and checks["clock"]["ok"]
    assert checks["camera cam00"]["ok"] and checks["disk"]["ok"]
    assert not checks["calibration"]["ok"] and "calibrate" in checks["calibration"]["hint"]
    assert code == EXIT_DATA and doc["go"] is False      # NO-GO on the calibration alone: exit 3


def test_doctor_without_a_rig_says_what_to_give(tmp_path, capsys):
    code, doc = dome(capsys, "doctor", "--store", tmp_path)
    assert doc["go"] is False and "--sim" in doc["checks"][0]["hint"]


def test_abort_with_nothing_running_says_so(tmp_path, capsys):
    code, doc = dome(capsys, "capture", "abort", "--store", tmp_path)
    assert code == 0 and doc["aborted"] is False


def test_the_daemon_refuses_to_serve_off_loopback_without_a_token(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DOME_DAEMON_TOKEN", raising=False)
    code, doc = dome(capsys, "daemon", "serve", "--store", tmp_path, "--host", "0.0.0.0")
    assert code == EXIT_USAGE and "without a token" in doc["error"]


def test_a_rig_that_is_not_installed_is_named(tmp_path, capsys, monkeypatch):
    import dome_host.rigs.providers as rig
    monkeypatch.setattr(rig, "entry_points", lambda group: [])
    code, doc = dome(capsys, "capture", "run", "--store", tmp_path, "--subject", "S1", "--sim",
                     "--allow-stale-calibration", "x")
    assert code == EXIT_USAGE and "no rig named 'sim'" in doc["error"]


@pytest.mark.slow
def test_bench_ingest_prints_its_three_ratios(tmp_path, capsys):
    code, doc = dome(capsys, "bench", "ingest", "--frames-per-camera", 2, "--disk", tmp_path, *RIG,
                     "--frame-period-us", 50000)
    assert {"ratio_vs_paper_load", "ratio_vs_disk", "session_time_ratio"} <= set(doc)
    assert doc["ratio_vs_paper_load"] > 0 and doc["ratio_vs_disk"] > 0
    assert doc["session"]["frames"] == 24 and 0.9 < doc["session_time_ratio"] < 1.5
