"""``dome calibrate``: status, a partial run through a rig provider, the QC page, and refusals."""

import json

import pytest

from dome_host.cli import main

RIG = ["--rig", "dome_sim.targets.provider:sim_rig", "--rig-opt", "n_leds=6"]


def test_status_without_a_set_is_missing(tmp_path, capsys):
    assert main(["--json", "calibrate", "status", "--store", str(tmp_path)]) == 3   # missing is not ok
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["state"] == "missing" and not out["ok"]


def test_a_partial_run_needs_an_earlier_set(tmp_path, capsys):
    code = main(["calibrate", "fiber", "--store", str(tmp_path), *RIG])
    assert code == 3
    assert "calibrate daily" in capsys.readouterr().err


def test_without_a_rig_it_says_how_to_name_one(tmp_path, capsys):
    assert main(["calibrate", "daily", "--store", str(tmp_path)]) == 2
    assert "--sim" in capsys.readouterr().err


@pytest.mark.slow
def test_daily_then_fiber_then_report(tmp_path, capsys):
    store = str(tmp_path / "store")
    assert main(["calibrate", "daily", "--store", store, *RIG]) == 0
    out = capsys.readouterr().out
    assert "[PASS] lights" in out and "verdict: PASS" in out
    assert main(["calibrate", "fiber", "--store", store, *RIG]) == 0
    assert main(["--json", "calibrate", "report", "--store", store]) == 0
    page = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["report"]
    text = open(page).read()
    assert text.count("data:image/png;base64,") == 3 and "Drift over days" in text
    assert main(["calibrate", "cameras", "--store", store, *RIG, "--rig-opt", 'missing_cameras=["cam02"]']) == 3
    assert "cam02" in capsys.readouterr().err
