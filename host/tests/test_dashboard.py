"""The dashboard in headless Chromium: live progress over the WebSocket, and the abort button.

Uses Debian's Chromium (``apt-get install chromium``) through Playwright's
Python API; the daemon runs on 127.0.0.1 at a random port with the simulated
rig, exactly as a technician's browser would meet it.
"""

from __future__ import annotations

import datetime as dt
import json
import shutil
import sys
from pathlib import Path

import pytest

from dome_formats.ledger import session_state
from dome_host.catalog import Catalog
from dome_host.daemon.server import BackgroundServer
from dome_host.protocol.dictionary import CONSTANTS

sys.path.insert(0, str(Path(__file__).resolve().parent))

pytestmark = pytest.mark.slow
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]


@pytest.fixture
def browser_page():
    if not Path(CHROMIUM).exists():
        pytest.skip("Debian's chromium is not installed (apt-get install chromium)")
    from playwright.sync_api import sync_playwright
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        try:
            yield browser.new_page()
        finally:
            browser.close()


def test_the_page_shows_live_progress_and_its_abort_button_stops_the_capture(tmp_path, browser_page):
    page = browser_page
    Catalog(tmp_path).add_calibration("cal", dt.datetime.now(dt.timezone.utc).isoformat(), 24.0, "calibration/x")
    with BackgroundServer(tmp_path, "test_session_cli_rigs:sim_rig",
                          {"n_leds": 60, "n_cameras": 3, "size_px": 32}) as daemon:
        page.goto(daemon.url + "/")
        page.wait_for_selector("#link.on", timeout=10_000)          # the WebSocket is live
        assert page.inner_text("#phase") == "idle"
        page.fill("#subject", "S0005")
        page.click("#start button[type=submit]")
        page.wait_for_function("document.querySelector('#frames').textContent.startsWith('0 /') === false"
                               " && parseInt(document.querySelector('#frames').textContent) > 0",
                               timeout=30_000)
        first = int(page.inner_text("#frames").split()[0])
        page.wait_for_function(f"parseInt(document.querySelector('#frames').textContent) > {first + 20}",
                               timeout=30_000)
        assert page.inner_text("#phase") == "capturing"
        assert "pass 0" in page.inner_text("#pass") and page.inner_text("#eta") != "\u2013"
        page.wait_for_selector("#cam-cam00 img[src^='data:image/png']", timeout=10_000)
        assert page.locator(".camera").count() == 3
        assert page.locator("#pressure-line").get_attribute("points")
        page.click("#abort")
        page.wait_for_function("document.querySelector('#phase').textContent === 'aborted'", timeout=15_000)
        assert "aborted" in page.inner_text("#faults")
        assert "resume" in page.inner_text("#faults")               # what to do, in plain words
        daemon.service.wait(10)
        state = daemon.service.state()
    assert state["capture"]["frames_done"] < state["capture"]["frames_total"]
    [session] = list(tmp_path.glob("sub-S0005/ses-*"))
    assert session_state(session).status == "incomplete"          # the stop document's
    assert any(json.loads(line).get("status") == "fault" for line in (session / "events.jsonl").open())


def test_with_a_token_the_browser_logs_in_once_and_the_dashboard_runs_on_the_cookie(tmp_path, browser_page):
    page = browser_page
    token = "a-long-enough-dashboard-token"
    Catalog(tmp_path).add_calibration("cal", dt.datetime.now(dt.timezone.utc).isoformat(), 24.0, "calibration/x")
    with BackgroundServer(tmp_path, "test_session_cli_rigs:sim_rig", {"n_leds": 30, "n_cameras": 1, "size_px": 16},
                          token=token) as daemon:
        reply = page.goto(daemon.url + "/")
        assert reply.status == 401 and page.locator("#token").count() == 1      # the login page
        page.fill("#token", "not-the-token-at-all")
        page.click("#login button[type=submit]")
        page.wait_for_function("document.querySelector('#message').textContent.includes('wrong')",
                               timeout=10_000)
        page.fill("#token", token)
        page.click("#login button[type=submit]")
        page.wait_for_selector("#link.on", timeout=15_000)          # the dashboard, its WebSocket live
        assert page.evaluate("document.cookie") == ""                  # HttpOnly: no script reads it
        [cookie] = page.context.cookies()
        assert cookie["httpOnly"] and cookie["sameSite"] == "Strict" and token not in cookie["value"]
        page.fill("#subject", "JohnSmith")                              # a name: the daemon says why not
        page.click("#start button[type=submit]")
        page.wait_for_function("document.querySelector('#message').textContent.includes('pseudonym')",
                               timeout=10_000)
        page.fill("#subject", "S0006")
        page.click("#start button[type=submit]")
        page.wait_for_function("parseInt(document.querySelector('#frames').textContent) > 0", timeout=30_000)
        page.click("#abort")
        page.wait_for_function("['aborted', 'complete'].includes(document.querySelector('#phase').textContent)",
                               timeout=15_000)
        daemon.service.wait(10)
        page.goto(daemon.url + "/docs")                                 # the API page, on the cookie too
        page.wait_for_selector("h2:has-text('POST /api/capture')", timeout=10_000)
        assert f"items.maximum={CONSTANTS['max_led_on_us']}" in page.inner_text("#api")
        # the token in the address, once: the browser keeps the cookie and the address drops the token
        other = page.context.browser.new_page()
        try:
            other.goto(f"{daemon.url}/?token={token}")
            other.wait_for_selector("#link.on", timeout=15_000)
            assert "token" not in other.url
        finally:
            other.close()
    assert list(tmp_path.glob("sub-S0006/ses-*"))
