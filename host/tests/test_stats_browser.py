"""The reflectance database browser in headless Chromium, over a 149-subject database.

Works without a network: the page and its script come from the daemon alone
(Chromium runs with background networking off, every request it makes is
recorded and must be the daemon's, and the page names no http(s) resource).
The answer time against the 200 ms budget is a benchmark, not a test:
``bench/stats_query.py`` (docs/statistics.md).
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import httpx
import numpy as np
import pytest

from dome_host.daemon.server import BackgroundServer
from dome_host.daemon.stats_routes import PAGE
from skin_model.stats.database import SubjectRecord, write_database

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
SKIN_TYPES_MF = {2: (8, 6), 3: (49, 18), 4: (40, 8), 5: (13, 2), 6: (4, 1)}   # Table 2: 149


def _database(folder: Path) -> Path:
    rng = np.random.default_rng(0)
    records, i = [], 0
    for st, (m, f) in SKIN_TYPES_MF.items():
        for gender, count in (("M", m), ("F", f)):
            for _ in range(count):
                regions = {str(r): {"rho_s": {"median": 0.1 + 0.02 * (st - 3), "iqr": 0.01, "n": 900},
                                    "m": {"median": 0.3 + 0.01 * rng.standard_normal(), "iqr": 0.02,
                                          "n": 900}} for r in range(1, 11)}
                hist = {str(r): {"edges": np.linspace(0, 1, 65).tolist(),
                                 "counts": rng.integers(0, 50, (3, 64)).tolist()} for r in range(1, 11)}
                records.append(SubjectRecord(
                    subject=f"S{i:04d}", age_years=float(rng.uniform(18, 70)), gender=gender,
                    skin_type=st, regions=regions, albedo_histograms=hist,
                    sigma_a=[0.03, 0.1, 0.2], sigma_s_prime=[1.1, 1.0, 0.9],
                    sigma_tr=[0.55, 0.98, 1.55]))
                i += 1
    return write_database(folder, records)


SVG_NAMESPACE = "http://www.w3.org/2000/svg"      # a name for createElementNS, never fetched


def test_the_page_references_no_http_resource():
    text = PAGE.read_text()
    urls = re.findall(r"(?:https?:)?//[A-Za-z0-9.-]+\.[A-Za-z]{2,}[^\s\"'<>)]*", text)
    assert [u for u in urls if u != SVG_NAMESPACE] == [], urls
    assert text.count(SVG_NAMESPACE) == 1 and "createElementNS(ns" in text
    assert not re.search(r"<(script|link|img|iframe)[^>]+(src|href)=", text)   # nothing loaded
    assert not re.search(r"@import|url\(", text)                              # CSS pulls nothing


@pytest.mark.slow
def test_the_browser_answers_a_group_query_from_149_subjects(tmp_path):
    if not Path(CHROMIUM).exists():
        pytest.skip("Debian's chromium is not installed (apt-get install chromium)")
    from playwright.sync_api import sync_playwright
    db = _database(tmp_path / "db")
    with BackgroundServer(tmp_path / "store", None, stats_db=db) as daemon:
        with httpx.Client(base_url=daemon.url) as client:
            r = client.get("/api/stats/query", params={"gender": "F", "skin_type": 3})
            assert r.status_code == 200 and r.json()["n"] == 18
            assert client.get("/api/stats/query", params={"skin_type": 9}).status_code == 422
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
            try:
                page = browser.new_page()
                asked = []
                page.on("request", lambda request: asked.append(request.url))
                page.goto(daemon.url + "/stats")
                page.wait_for_function("document.querySelector('#status').textContent.includes('of 149')",
                                       timeout=15_000)
                page.check("input[name=gender][value=F]")
                page.select_option("#skin_type", "3")
                page.click("#go")
                page.wait_for_function(
                    "document.querySelector('#status').textContent.startsWith('18 of 149')",
                    timeout=15_000)
                assert page.locator("#params tr").count() == 11          # header + 10 regions
                assert "0.1000" in page.inner_text("#params")            # rho_s of type III
                assert page.locator("#hist svg").count() == 10
                assert asked and all(u.startswith(daemon.url + "/") for u in asked), asked
            finally:
                browser.close()


@pytest.mark.slow
def test_without_a_database_the_query_says_what_to_do(tmp_path):
    with BackgroundServer(tmp_path, None) as daemon:
        r = httpx.get(daemon.url + "/api/stats/query")
    assert r.status_code == 404 and "--stats-db" in r.json()["hint"]
