"""Capture requests the daemon must refuse with a 422 and a sentence, never a 500, before any folder exists.

The store has a fresh calibration and the rig is the simulated one, so a
request that got past validation would start a capture and create its
session folder; each refusal is checked on the store too.
"""

from __future__ import annotations

import datetime as dt
import json
import sys
import time
from pathlib import Path

import pytest
from starlette.testclient import TestClient

from dome_host.catalog import Catalog
from dome_host.daemon.app import create_app
from dome_host.daemon.service import DaemonService
from dome_host.protocol.dictionary import CONSTANTS

sys.path.insert(0, str(Path(__file__).resolve().parent))

RIG = "test_session_cli_rigs:sim_rig"
URL = "http://127.0.0.1:8750"          # the address the in-process client speaks as; nothing binds it
OK = {"subject": "S0001"}
N_LEDS, MAX_STEPS = CONSTANTS["n_leds"], CONSTANTS["max_steps"]

MALFORMED = {
    "subject a number": {"subject": 123},
    "subject a name": {"subject": "JohnSmith"},
    "subject blank": {"subject": ""},
    "subject with a space": {"subject": "S 0042"},
    "subject missing": {"exposures_us": [4000]},
    "exposures a string": {**OK, "exposures_us": "abc"},
    "exposures of strings": {**OK, "exposures_us": ["4000"]},
    "exposure zero": {**OK, "exposures_us": [0]},
    "exposure negative": {**OK, "exposures_us": [-4000]},
    "exposure fractional": {**OK, "exposures_us": [4000.5]},
    "exposure past the LED on-time limit": {**OK, "exposures_us": [CONSTANTS["max_led_on_us"] + 1],
                                            "frame_period_us": 2 * CONSTANTS["max_led_on_us"]},
    "settle and exposure reach the on-time limit": {**OK, "exposures_us": [CONSTANTS["max_led_on_us"]],
                                                    "settle_us": 1, "frame_period_us": 400_000},
    "exposures empty": {**OK, "exposures_us": []},
    "repair passes fractional": {**OK, "max_repair_passes": 2.5},
    "repair passes negative": {**OK, "max_repair_passes": -1},
    "repair passes a boolean": {**OK, "max_repair_passes": True},
    "repair passes huge": {**OK, "max_repair_passes": 10 ** 30},
    "period negative": {**OK, "frame_period_us": -83_334},
    "period under the flash-rate cap": {**OK, "frame_period_us": CONSTANTS["min_period_us"] - 1,
                                        "exposures_us": [1000]},
    "period a string": {**OK, "frame_period_us": "fast"},
    "exposure does not fit the period": {**OK, "frame_period_us": 40_000, "exposures_us": [39_000]},
    "more steps than the firmware holds": {**OK, "leds": list(range(N_LEDS)),
                                           "exposures_us": [1000, 2000, 3000]},
    "longer than the firmware's sequence cap": {**OK, "leds": list(range(N_LEDS)),
                                                "frame_period_us": CONSTANTS["max_plan_us"] // 100},
    "LED out of range": {**OK, "leds": [N_LEDS]},
    "LED negative": {**OK, "leds": [-1]},
    "LED twice": {**OK, "leds": [3, 3]},
    "LEDs empty": {**OK, "leds": []},
    "LEDs a string": {**OK, "leds": "all"},
    "unknown order": {**OK, "order": "random"},
    "unknown key": {**OK, "colour": "blue"},
    "override reason blank": {**OK, "allow_stale_calibration": "   "},
    "override reason empty": {**OK, "allow_stale_calibration": ""},
    "override reason with a newline": {**OK, "allow_stale_calibration": "ok\nforged log line"},
    "resume blank": {"resume": " "},
    "resume with a plan": {"resume": "0123abcd", "exposures_us": [4000]},
    "resume with a condition": {"resume": "0123abcd", "condition": "cold"},
    "condition unknown": {**OK, "condition": "wet"},
    "age negative": {**OK, "age_years": -1},
    "age past the bound": {**OK, "age_years": 131},
    "age fractional": {**OK, "age_years": 34.5},
    "age a string": {**OK, "age_years": "34"},
    "gender unknown": {**OK, "gender": "x"},
    "skin type VII": {**OK, "skin_type": 7},
    "skin type zero": {**OK, "skin_type": 0},
    "skin type a numeral string": {**OK, "skin_type": "III"},
    "body an array": [OK],
    "body a string": "S0001",
    "body null": None,
    "deep nesting": json.loads("[" * 500 + "]" * 500),
}
RAW = {
    "period NaN": b'{"subject": "S0001", "frame_period_us": NaN}',
    "exposure Infinity": b'{"subject": "S0001", "exposures_us": [Infinity]}',
    "not JSON": b'{"subject": ',
    "nesting past the recursion limit": b'{"subject": ' + b"[" * 30_000 + b"]" * 30_000 + b"}",
    "empty body": b"",
}


@pytest.fixture(scope="module")
def daemon(tmp_path_factory):
    store = tmp_path_factory.mktemp("store")
    Catalog(store).add_calibration("cal", dt.datetime.now(dt.timezone.utc).isoformat(), 24.0,
                                   "calibration/x")
    service = DaemonService(store, RIG, {"n_leds": 4, "n_cameras": 1, "size_px": 16}, url=URL)
    with TestClient(create_app(service), base_url=URL) as client:
        yield client, service, store


def refused(daemon, reply) -> dict:
    client, service, store = daemon
    assert reply.status_code == 422, reply.text
    doc = reply.json()
    assert doc["ok"] is False and doc["code"] == 2 and doc["error"]
    assert not service.busy and not list(store.glob("sub-*"))
    return doc


@pytest.mark.parametrize("name", MALFORMED)
def test_a_malformed_capture_request_is_422_and_creates_nothing(daemon, name):
    client = daemon[0]
    doc = refused(daemon, client.post("/api/capture", json=MALFORMED[name]))
    assert "traceback" not in doc["error"].lower()


@pytest.mark.parametrize("name", RAW)
def test_a_body_that_is_not_a_request_is_422_and_creates_nothing(daemon, name):
    client = daemon[0]
    refused(daemon, client.post("/api/capture", content=RAW[name],
                                headers={"content-type": "application/json"}))


def test_the_refusal_says_which_limit_and_where_it_comes_from(daemon):
    client = daemon[0]
    doc = refused(daemon, client.post("/api/capture", json=MALFORMED["more steps than the firmware holds"]))
    assert f"at most {MAX_STEPS}" in doc["error"]
    doc = refused(daemon, client.post("/api/capture", json=MALFORMED["override reason blank"]))
    assert "allow_stale_calibration" in doc["error"] and "blank" in doc["error"]
    doc = refused(daemon, client.post("/api/capture", json=MALFORMED["subject a name"]))
    assert "pseudonym" in doc["error"]


def test_the_bounds_in_the_openapi_document_are_the_firmware_s(daemon):
    schema = daemon[0].get("/openapi.json").json()["components"]["schemas"]["CaptureBody"]["properties"]
    assert schema["exposures_us"]["items"]["maximum"] == CONSTANTS["max_led_on_us"]
    assert schema["exposures_us"]["maxItems"] == MAX_STEPS
    assert schema["frame_period_us"]["minimum"] == CONSTANTS["min_period_us"]
    assert schema["leds"]["anyOf"][0]["items"]["maximum"] == N_LEDS - 1


def test_the_subject_facts_reach_the_capture_request_with_the_declared_vocabulary(daemon):
    from dome_formats.subject import CONDITIONS
    from dome_host.daemon.models import CaptureBody
    from dome_host.session.subject_at_capture import SubjectAtCapture

    schema = daemon[0].get("/openapi.json").json()["components"]["schemas"]["CaptureBody"]["properties"]
    assert schema["condition"]["anyOf"][0]["enum"] == list(CONDITIONS)
    assert schema["skin_type"]["anyOf"][0]["maximum"] == 6
    body = CaptureBody(subject="S0001", condition="makeup", age_years=27, gender="F", skin_type=2)
    assert body.to_request().subject_at_capture == SubjectAtCapture("makeup", 27, "F", 2)
    assert CaptureBody(subject="S0001").to_request().subject_at_capture is None


@pytest.mark.slow
def test_a_plan_the_rig_makes_too_long_is_refused_before_its_session_folder_exists(tmp_path):
    """Every LED of a 130-LED rig at 3 exposures is 390 steps: the firmware holds 384."""
    Catalog(tmp_path).add_calibration("cal", dt.datetime.now(dt.timezone.utc).isoformat(), 24.0,
                                      "calibration/x")
    service = DaemonService(tmp_path, RIG, {"n_leds": 130, "n_cameras": 1, "size_px": 16}, url=URL)
    with TestClient(create_app(service), base_url=URL) as client:
        reply = client.post("/api/capture", json={**OK, "exposures_us": [1000, 4000, 16000]})
        assert reply.status_code == 200           # the rig's LED count is known only once it is open
        assert service.wait(60)
        state = client.get("/api/state").json()
    assert state["capture"]["phase"] == "failed"
    assert f"at most {MAX_STEPS}" in state["last_error"]["error"]
    assert not list(tmp_path.glob("sub-*"))
