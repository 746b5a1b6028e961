"""The catalog: pseudonymous subjects, sessions, calibrations, and the stale-calibration refusal."""

from __future__ import annotations

import datetime as dt
import json
import sqlite3

import pytest

from dome_host.catalog import CATALOG, Catalog, StaleCalibration
from dome_host.errors import EXIT_DATA, UsageError


def _iso(hours_ago: float) -> str:
    return (dt.datetime.now(dt.timezone.utc) - dt.timedelta(hours=hours_ago)).isoformat()


def test_subjects_are_pseudonymous_codes_and_the_schema_has_no_name_column(tmp_path):
    catalog = Catalog(tmp_path)
    catalog.add_subject("S0042", skin_type="III", gender="f", age_years=31)
    assert catalog.subject("S0042")["skin_type"] == "III"
    for bad in ("Jane Doe", "", "Müller", "a/b"):
        with pytest.raises(UsageError, match="pseudonymous"):
            catalog.add_subject(bad)
    columns = {row[1] for table in ("subjects", "sessions", "calibrations")
               for row in sqlite3.connect(tmp_path / CATALOG).execute(f"PRAGMA table_info({table})")}
    assert not {"name", "first_name", "last_name", "surname", "email"} & columns


def test_a_fresh_calibration_is_used(tmp_path):
    catalog = Catalog(tmp_path)
    catalog.add_calibration("old", _iso(30), 24.0, "calibration/old")
    catalog.add_calibration("new", _iso(2), 24.0, "calibration/new")
    block = catalog.calibration_for_capture()
    assert block["uid"] == "new" and "override" not in block
    assert block["folder"] == "../../calibration/new"      # relative to the session folder


def test_a_stale_calibration_is_refused_without_an_override(tmp_path):
    catalog = Catalog(tmp_path)
    catalog.add_calibration("c1", _iso(30), 24.0, "calibration/c1")
    with pytest.raises(StaleCalibration, match="older than its validity window") as err:
        catalog.calibration_for_capture()
    assert err.value.code == EXIT_DATA and "--allow-stale-calibration" in err.value.hint


def test_no_calibration_at_all_is_refused_too(tmp_path):
    with pytest.raises(StaleCalibration, match="no calibration"):
        Catalog(tmp_path).calibration_for_capture()


def test_an_override_is_recorded_in_the_manifest_block_and_the_catalog(tmp_path):
    catalog = Catalog(tmp_path)
    catalog.add_calibration("c1", _iso(30), 24.0, "calibration/c1")
    block = catalog.calibration_for_capture("Fluorilon target away for cleaning")
    assert block["override"]["reason"] == "Fluorilon target away for cleaning"
    assert block["override"]["age_hours"] > 24
    folder = tmp_path / "sub-S1" / "ses-1"
    folder.mkdir(parents=True)
    manifest = {"uid": "u-1", "subject": "S1", "time": _iso(0), "status": "capturing", "calibration": block}
    (folder / "session.json").write_text(json.dumps(manifest))
    catalog.add_session(manifest, folder)
    [row] = catalog.sessions()
    assert row["calibration_uid"] == "c1"
    assert row["calibration_override"]["reason"] == "Fluorilon target away for cleaning"


def test_sync_rebuilds_the_catalog_from_the_folders(tmp_path):
    cal = tmp_path / "calibration" / "20260101T000000Z"
    cal.mkdir(parents=True)
    (cal / "qc.json").write_text(json.dumps({"uid": "cal-9", "time": _iso(1), "valid_hours": 12}))
    for i, status in enumerate(("complete", "incomplete")):
        ses = tmp_path / "sub-S0009" / f"ses-{i}"
        ses.mkdir(parents=True)
        (ses / "session.json").write_text(json.dumps({"uid": f"uid-{i}", "subject": "S0009", "time": _iso(i),
                                                      "status": status, "calibration": {"uid": "cal-9"}}))
    (tmp_path / "sub-S0009" / "ses-broken").mkdir()
    (tmp_path / "sub-S0009" / "ses-broken" / "session.json").write_text("{not json")
    catalog = Catalog(tmp_path)
    assert catalog.sync() == {"calibrations": 1, "sessions": 2}
    assert catalog.latest_calibration()["valid_hours"] == 12
    assert [s["status"] for s in catalog.sessions(subject="S0009")] == ["incomplete", "complete"]
    assert catalog.find_session("uid-1")["folder"].endswith("ses-1")
    with pytest.raises(UsageError, match="2 sessions"):
        catalog.find_session("uid")


def test_a_session_updates_its_row_as_it_finishes(tmp_path):
    catalog = Catalog(tmp_path)
    folder = tmp_path / "sub-S2" / "ses-1"
    folder.mkdir(parents=True)
    catalog.add_session({"uid": "u2", "subject": "S2", "time": _iso(0), "status": "capturing"}, folder)
    catalog.update_session("u2", "complete", frames=4800, missing=0)
    [row] = catalog.sessions(status="complete")
    assert (row["frames"], row["missing"], row["path"]) == (4800, 0, "sub-S2/ses-1")
