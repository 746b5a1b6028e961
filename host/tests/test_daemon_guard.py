"""The daemon's front door, over a real socket: no foreign page, no foreign Host, no big or non-JSON body.

Each test starts the daemon on 127.0.0.1 at a port of its own (bound to 0)
with the simulated rig and a store whose calibration is fresh, so a request
that got through would start a real capture; "nothing captured" is checked
on the store itself.
"""

from __future__ import annotations

import asyncio
import datetime as dt
import json
import socket
import sys
import time
from pathlib import Path

import httpx
import pytest
import websockets

from dome_host.catalog import Catalog
from dome_host.daemon.guard import COOKIE, MAX_BODY_BYTES
from dome_host.daemon.server import BackgroundServer

sys.path.insert(0, str(Path(__file__).resolve().parent))

RIG = "test_session_cli_rigs:sim_rig"
SMALL_RIG = {"n_leds": 4, "n_cameras": 1, "size_px": 16}
TOKEN = "a-long-enough-test-token"
EVIL = "http://evil.example"
# how long a refused request may take: a refusal reads nothing more, so it is immediate; 10 s is
# the margin for this loaded 2-core machine, far below what reading 400 MB would take
REPLY_WITHIN_S = 10.0


@pytest.fixture
def store(tmp_path) -> Path:
    Catalog(tmp_path).add_calibration("cal", dt.datetime.now(dt.timezone.utc).isoformat(), 24.0,
                                      "calibration/x")
    return tmp_path


def nothing_captured(daemon, store: Path) -> None:
    time.sleep(0.3)                  # a capture that had started would be busy by now
    assert not daemon.service.busy
    assert daemon.service.state()["capture"]["phase"] == "idle"
    assert not list(store.glob("sub-*"))


def test_a_cross_site_text_plain_post_is_refused_and_nothing_is_captured(store):
    body = json.dumps({"subject": "S0001"})
    with BackgroundServer(store, RIG, SMALL_RIG) as daemon:
        # what a foreign page's <form enctype=text/plain> or fetch(no-cors) sends
        cross = httpx.post(daemon.url + "/api/capture", content=body,
                           headers={"content-type": "text/plain", "origin": EVIL})
        assert cross.status_code == 403 and "evil.example" in cross.json()["error"]
        fetched = httpx.post(daemon.url + "/api/capture", content=body,
                             headers={"content-type": "text/plain", "sec-fetch-site": "cross-site"})
        assert fetched.status_code == 403
        sandboxed = httpx.post(daemon.url + "/api/capture", json={"subject": "S0001"},
                               headers={"origin": "null"})
        assert sandboxed.status_code == 403
        # the same body without an Origin (a script on the machine) still must say it is JSON
        plain = httpx.post(daemon.url + "/api/capture", content=body, headers={"content-type": "text/plain"})
        assert plain.status_code == 415 and "application/json" in plain.json()["error"]
        form = httpx.post(daemon.url + "/api/capture", data={"subject": "S0001"})
        assert form.status_code == 415
        nothing_captured(daemon, store)
        # the dashboard's own origin is served (the request itself is refused: no subject pseudonym)
        own = httpx.post(daemon.url + "/api/capture", json={"subject": "Jane"}, headers={"origin": daemon.url})
        assert own.status_code == 422


def test_a_foreign_host_is_refused_for_http_and_the_websocket(store):
    with BackgroundServer(store, RIG, SMALL_RIG) as daemon:
        port = daemon.url.rsplit(":", 1)[1]
        # a DNS-rebinding page reaches 127.0.0.1 under its own name
        rebound = httpx.get(daemon.url + "/api/state", headers={"host": f"evil.example:{port}"})
        assert rebound.status_code == 403 and "Host" in rebound.json()["error"]
        assert httpx.get(daemon.url + "/", headers={"host": f"evil.example:{port}"}).status_code == 403
        for alias in (f"localhost:{port}", f"127.0.0.1:{port}"):
            assert httpx.get(daemon.url + "/api/state", headers={"host": alias}).status_code == 200

        async def handshake(**kwargs):
            async with websockets.connect(daemon.url.replace("http", "ws") + "/ws/state", **kwargs) as ws:
                return json.loads(await asyncio.wait_for(ws.recv(), REPLY_WITHIN_S))

        with pytest.raises(websockets.InvalidStatus):
            asyncio.run(handshake(additional_headers={"host": f"evil.example:{port}"}))
        assert "capture" in asyncio.run(handshake(origin=daemon.url))


def test_a_websocket_from_a_foreign_origin_receives_nothing(store):
    with BackgroundServer(store, RIG, SMALL_RIG) as daemon:
        async def handshake(origin):
            async with websockets.connect(daemon.url.replace("http", "ws") + "/ws/state", origin=origin) as ws:
                return await asyncio.wait_for(ws.recv(), REPLY_WITHIN_S)

        with pytest.raises(websockets.InvalidStatus) as refused:
            asyncio.run(handshake(EVIL))
        assert refused.value.response.status_code == 403
        assert "subject" not in refused.value.response.body.decode(errors="replace")
        assert "capture" in json.loads(asyncio.run(handshake(daemon.url)))


def _raw(url: str, head: bytes, chunks, pause_s: float = 0.0) -> tuple[bytes, int]:
    """Send ``head`` then ``chunks`` (stopping when the server answers); the reply and bytes sent."""
    host, port = url.split("//")[1].split(":")
    sent = 0
    with socket.create_connection((host, int(port)), timeout=REPLY_WITHIN_S) as sock:
        sock.sendall(head)
        sock.setblocking(False)
        reply = b""
        for chunk in chunks:
            try:
                reply += sock.recv(65536)
            except BlockingIOError:
                pass
            if reply:
                break
            try:
                sock.sendall(chunk)
            except (BlockingIOError, BrokenPipeError, ConnectionResetError):
                break
            sent += len(chunk)
            time.sleep(pause_s)
        sock.settimeout(REPLY_WITHIN_S)
        deadline = time.monotonic() + REPLY_WITHIN_S
        while b"\r\n\r\n" not in reply and time.monotonic() < deadline:
            try:
                data = sock.recv(65536)
            except (ConnectionResetError, TimeoutError):
                break
            if not data:
                break
            reply += data
    return reply, sent


def test_an_oversized_body_is_refused_with_413_before_it_is_read(store):
    with BackgroundServer(store, RIG, SMALL_RIG) as daemon:
        hostport = daemon.url.split("//")[1]
        declared = 400_000_000
        head = (f"POST /api/capture HTTP/1.1\r\nHost: {hostport}\r\nContent-Type: application/json\r\n"
                f"Content-Length: {declared}\r\n\r\n").encode()
        t0 = time.monotonic()
        reply, sent = _raw(daemon.url, head, [b" " * 4096])      # 4 KiB of the 400 MB, then silence
        assert reply.startswith(b"HTTP/1.1 413"), reply[:200]
        assert time.monotonic() - t0 < REPLY_WITHIN_S and sent <= 4096
        # a chunked body without a length is cut as soon as it passes the limit
        head = (f"POST /api/capture HTTP/1.1\r\nHost: {hostport}\r\nContent-Type: application/json\r\n"
                "Transfer-Encoding: chunked\r\n\r\n").encode()
        chunk = b"4000\r\n" + b" " * 0x4000 + b"\r\n"
        reply, sent = _raw(daemon.url, head, [chunk] * 4096, pause_s=0.01)     # up to 64 MiB offered
        assert reply.startswith(b"HTTP/1.1 413"), reply[:200]
        # what the daemon had taken when it answered: the limit, and what was in flight on the socket
        assert sent < MAX_BODY_BYTES + 4 * 1024 * 1024, sent
        assert b"larger than" in reply
        nothing_captured(daemon, store)


def test_a_browser_trades_the_token_for_a_cookie_once_and_a_wrong_token_gets_nothing(store):
    with BackgroundServer(store, RIG, SMALL_RIG, token=TOKEN) as daemon:
        url = daemon.url
        with httpx.Client(base_url=url) as browser:
            page = browser.get("/", headers={"accept": "text/html"})
            assert page.status_code == 401 and "token" in page.text and "<form" in page.text
            wrong = browser.get("/?token=not-the-token-at-all")
            assert wrong.status_code == 401 and COOKIE not in browser.cookies
            assert browser.post("/api/login", json={"token": "not-the-token-at-all"}).status_code == 401
            assert COOKIE not in browser.cookies
            with httpx.Client(base_url=url, cookies={COOKIE: "0" * 64}) as forger:
                assert forger.get("/api/state").status_code == 401
            login = browser.get(f"/?token={TOKEN}", follow_redirects=False)
            assert login.status_code == 303 and login.headers["location"] == "/"
            cookie = login.headers["set-cookie"]
            assert "HttpOnly" in cookie and "SameSite=Strict" in cookie and TOKEN not in cookie
            assert browser.get("/").status_code == 200           # the cookie, no header
            assert browser.get("/api/state").status_code == 200
            assert browser.get("/static/dashboard.js").status_code == 200
            value = browser.cookies[COOKIE]

            async def handshake(headers):
                async with websockets.connect(url.replace("http", "ws") + "/ws/state", origin=url,
                                              additional_headers=headers) as ws:
                    return json.loads(await asyncio.wait_for(ws.recv(), REPLY_WITHIN_S))

            assert "capture" in asyncio.run(handshake({"cookie": f"{COOKIE}={value}"}))
            with pytest.raises(websockets.InvalidStatus):
                asyncio.run(handshake({"cookie": f"{COOKIE}={'0' * 64}"}))
            assert browser.post("/api/logout").status_code == 200
            assert browser.get("/api/state").status_code == 401
        with httpx.Client(base_url=url) as other:
            assert other.post("/api/login", json={"token": TOKEN}).json()["ok"]
            assert other.get("/api/state").status_code == 200
        assert httpx.get(url + "/api/state", headers={"authorization": f"Bearer {TOKEN}"}).status_code == 200
        nothing_captured(daemon, store)
