"""Stored XSS (issue 16, H2): run names carrying HTML and script, planted over REST, reach every
markdown the dashboard shows them in (the runs table, the review line, the events list) and its
notifications — in headless Chromium no script runs, no element is created, and the operator
reads the name as typed."""

from __future__ import annotations

from typing import Any

import httpx
import pytest

from backend.service import Service
from frontend.markup import html_text, md_text
from tests.frontend.conftest import TOKEN, ServedApp, wait_for

# each payload, if it ran, would count itself into top.__pwned
PAYLOADS = [
    '<iframe srcdoc="<script>top.__pwned=(top.__pwned||0)+1</script>"></iframe>',
    "<img src=x onerror=\"top.__pwned=(top.__pwned||0)+1\">",
    "<svg onload=\"top.__pwned=(top.__pwned||0)+1\"></svg>",
    "[click me](javascript:top.__pwned=(top.__pwned||0)+1) **bold** | cell | &lt;b&gt;",
]
TRAPS = """() => ({
  pwned: window.__pwned || 0,
  dialogs: window.__dialogs || 0,
  planted: document.querySelectorAll(
      'iframe, img[src="x"], svg[onload], [onerror], a[href^="javascript"]').length,
})"""


def test_md_text_renders_as_typed_and_forms_no_markup() -> None:
    assert md_text("cam0") == "cam0"
    assert md_text("a<b>|c") == "a\\<b\\>\\|c"
    assert md_text("line\nbreak\x00") == "line break "
    assert md_text("x" * 400).endswith("…") and len(md_text("x" * 400)) == 300
    assert html_text('<a href="x">') == "&lt;a href=&quot;x&quot;&gt;"


@pytest.fixture(scope="module")
def page(browser: Any, served: ServedApp) -> Any:
    pg = browser.new_page()
    pg.set_default_timeout(90_000)  # a loaded 2-core machine
    pg.add_init_script("window.__dialogs = 0; window.alert = window.confirm = "
                       "window.prompt = () => { window.__dialogs += 1; };")
    pg.on("dialog", lambda d: d.dismiss())
    pg.goto(f"{served.url}/?token={TOKEN}")
    pg.get_by_role("tab", name="Runs").wait_for()
    yield pg
    pg.close()


def test_run_names_with_html_show_as_text_and_run_no_script(page: Any, served: ServedApp,
                                                           service: Service,
                                                           dashboard: Any) -> None:
    auth = {"Authorization": f"Bearer {TOKEN}"}
    with httpx.Client(base_url=served.url, headers=auth, timeout=10) as client:
        for name in PAYLOADS:  # each run start/stop: a table row, events, notifications
            assert client.post("/api/v1/runs", json={"name": name}).status_code == 201
            assert client.post("/api/v1/runs/current/stop").status_code == 200
    page.get_by_role("tab", name="Runs").click()
    # the table shows each name literally (the first payload's text, tags and all)
    page.get_by_text('<iframe srcdoc="<script>', exact=False).first.wait_for()
    page.get_by_text("<img src=x onerror=", exact=False).first.wait_for()
    page.get_by_text("[click me](javascript:", exact=False).first.wait_for()
    last = service.run_id  # None: every run stopped; review the last one stored
    assert last is None
    # the review line names the run too
    page.get_by_role("button", name="Load curves").click()
    page.get_by_text("samples", exact=False).first.wait_for()
    # the events list (Control tab) carries the run-start/run-stop texts
    page.get_by_role("tab", name="Control").click()
    wait_for(lambda: page.get_by_text("<svg onload=", exact=False).count() > 0, 15.0,
             "the events list to show the planted name")
    page.wait_for_timeout(1500)  # let any image error or frame load fire
    traps = page.evaluate(TRAPS)
    assert traps == {"pwned": 0, "dialogs": 0, "planted": 0}, traps
