"""The daemon's API: state, capture, abort, sessions, live WebSocket state, and the token rule."""

from __future__ import annotations

import datetime as dt
import json
import sys
import time
from pathlib import Path

import pytest
from starlette.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from dome_formats.ledger import session_state
from dome_host.catalog import Catalog
from dome_host.daemon.app import create_app
from dome_host.daemon.server import BackgroundServer, is_loopback, resolve_token, serve
from dome_host.daemon.service import DaemonService
from dome_host.errors import HardwareError, UsageError

sys.path.insert(0, str(Path(__file__).resolve().parent))

RIG = "test_session_cli_rigs:sim_rig"
TOKEN = "a-long-enough-test-token"
URL = "http://127.0.0.1:8750"          # the address the in-process clients below speak as; nothing binds it
WS = "ws://127.0.0.1:8750/ws/state"


def service_at(store: Path, *args) -> DaemonService:
    return DaemonService(store, *args, url=URL)


def client_of(app) -> TestClient:
    return TestClient(app, base_url=URL)


def fresh_store(path: Path) -> Path:
    Catalog(path).add_calibration("cal", dt.datetime.now(dt.timezone.utc).isoformat(), 24.0, "calibration/x")
    return path


def wait_for(client, until, timeout_s=60.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        state = client.get("/api/state").json()
        if until(state):
            return state
        time.sleep(0.05)
    raise AssertionError(f"timed out: {state}")


def test_only_loopback_may_go_without_a_token():
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.20")
    assert resolve_token("127.0.0.1", None) is None
    with pytest.raises(UsageError, match="without a token"):
        resolve_token("0.0.0.0", None)
    assert resolve_token("0.0.0.0", TOKEN) == TOKEN
    with pytest.raises(UsageError, match="shorter"):
        resolve_token("0.0.0.0", "short")


def test_a_busy_port_is_reported_before_the_daemon_says_it_serves(tmp_path, capsys):
    import socket
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        with pytest.raises(UsageError, match="cannot listen"):  # exit 2: choose another port
            serve(tmp_path, port=holder.getsockname()[1])
    assert "serving" not in capsys.readouterr().out


def test_with_a_token_every_request_needs_the_bearer_header(tmp_path):
    app = create_app(service_at(tmp_path, RIG), token=TOKEN)
    with client_of(app) as client:
        for path in ("/", "/api/state", "/api/sessions", "/static/dashboard.js"):
            assert client.get(path).status_code == 401
        assert client.post("/api/abort").status_code == 401
        assert client.get("/api/state", headers={"Authorization": "Bearer wrong-token-of-length"}).status_code == 401
        good = {"Authorization": f"Bearer {TOKEN}"}
        assert client.get("/api/state", headers=good).status_code == 200
        with pytest.raises(WebSocketDisconnect) as closed:
            with client.websocket_connect(WS) as ws:
                ws.receive_text()
        assert closed.value.code == 1008
        with client.websocket_connect(WS, headers=good) as ws:
            assert "capture" in json.loads(ws.receive_text())


def test_a_stale_calibration_is_refused_before_anything_lights(tmp_path):
    with client_of(create_app(service_at(tmp_path, RIG))) as client:
        reply = client.post("/api/capture", json={"subject": "S0001"})
        assert reply.status_code == 409
        assert "no calibration" in reply.json()["error"] and "allow-stale" in reply.json()["hint"]
        bad = client.post("/api/capture", json={"subject": "S0001", "colour": "blue"})
        assert bad.status_code == 422 and "colour" in bad.json()["error"]
        assert client.post("/api/capture", json={"subject": "Jane Doe"}).status_code == 422
        assert not client.get("/api/state").json()["daemon"]["busy"]


@pytest.mark.slow
def test_a_capture_runs_streams_its_state_and_lands_in_the_catalog(tmp_path):
    service = service_at(fresh_store(tmp_path), RIG, {"n_leds": 8, "n_cameras": 2, "size_px": 24})
    with client_of(create_app(service)) as client:
        assert client.post("/api/capture", json={"subject": "S0003", "frame_period_us": 50_000}).json()["ok"]
        assert client.post("/api/capture", json={"subject": "S0003"}).status_code == 409
        seen = []
        with client.websocket_connect(WS) as ws:
            while True:
                state = json.loads(ws.receive_text())
                seen.append(state["capture"]["frames_done"])
                if state["last_result"] or state["last_error"]:
                    break
        assert state["last_result"]["status"] == "complete", state["last_error"]
        assert len(set(seen)) > 3 and seen == sorted(seen)         # progress arrived as it happened
        capture = state["capture"]
        assert capture["frames_done"] == capture["frames_total"] == 32
        thumb = capture["cameras"]["cam00"]["thumbnail"]
        assert thumb["png"].startswith("data:image/png;base64,") and 0 <= thumb["saturated_fraction"] <= 1
        assert capture["vacuum_available"] and capture["vacuum_kpa"]
        [row] = client.get("/api/sessions").json()["sessions"]
        assert row["subject"] == "S0003" and row["status"] == "complete" and row["frames"] == 32
        detail = client.get(f"/api/sessions/{row['uid'][:8]}?validate=true").json()
        assert detail["validation"]["ok"]


@pytest.mark.slow
def test_abort_stops_the_capture_and_keeps_its_frames(tmp_path):
    with BackgroundServer(fresh_store(tmp_path), RIG, {"n_leds": 40, "n_cameras": 2}) as daemon:
        import httpx
        url = daemon.url
        assert httpx.post(url + "/api/capture", json={"subject": "S0004", "frame_period_us": 50_000}).json()["ok"]
        deadline = time.monotonic() + 30
        while httpx.get(url + "/api/state").json()["capture"]["frames_done"] < 10:
            assert time.monotonic() < deadline
            time.sleep(0.05)
        assert httpx.post(url + "/api/abort").json()["aborted"]
        daemon.service.wait(10)
        state = httpx.get(url + "/api/state").json()
    assert state["capture"]["phase"] == "aborted"
    assert "aborted" in state["last_error"]["error"] and state["last_error"]["code"] == 13
    assert 10 <= state["capture"]["frames_done"] < state["capture"]["frames_total"]
    [session] = list(tmp_path.glob("sub-S0004/ses-*"))
    assert session_state(session).status == "incomplete"
