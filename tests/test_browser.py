"""End to end in a real headless Chromium (Debian's `chromium`, driven by Playwright).

Locally the test skips when the browser or Playwright is missing and says how to install them;
in CI (CI=true) it fails instead. The dashboard's own points and the README's screenshots are in
tests/test_dashboard.py.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest

from app import App
from helpers import wait_until

pytestmark = pytest.mark.browser

CHROMIUM = os.environ.get("VMC_CHROMIUM", "/usr/bin/chromium")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage"]
INSTALL = "install it with `apt-get install -y chromium` and `pip install playwright` (never `playwright install`)"


def need_browser() -> None:
    """Skip without Chromium or Playwright, saying how to install them; in CI (CI=true), fail."""
    missing = _missing()
    if missing:
        message = f"{missing}: {INSTALL}"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(message)
        pytest.skip(message)


def _missing() -> str | None:
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "Playwright is not installed"
    if not (Path(CHROMIUM).is_file() or shutil.which(CHROMIUM)):
        return f"Chromium not found at {CHROMIUM}"
    return None


@pytest.fixture(scope="module")
def browser():
    need_browser()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=FLAGS, headless=True)
        yield browser
        browser.close()


def open_app(browser, app: App, width: int = 1400, height: int = 900):
    page = browser.new_page(viewport={"width": width, "height": height})
    page.goto(f"http://127.0.0.1:{app.port}")
    page.get_by_role("button", name="Step").wait_for(timeout=60_000)
    page.wait_for_function("!document.body.innerText.includes('Connecting...')", timeout=60_000)
    return page


def shown_step(page) -> int:
    match = re.search(r"step (\d+)", page.inner_text("body"))
    assert match, "no step count in the page"
    return int(match.group(1))




def test_page_loads_renders_and_obeys_clicks(browser, tmp_path):
    app = App(port=0, environment_map=False)
    try:
        page = open_app(browser, app)
        canvas = page.locator("canvas").first
        canvas.wait_for(timeout=10_000)
        box = canvas.bounding_box()
        assert box and box["width"] > 300 and box["height"] > 300

        page.get_by_role("button", name="Step").click()
        assert wait_until(lambda: app.session.learner.t == 1)
        assert wait_until(lambda: shown_step(page) == 1)

        app.session.set_speed(500)  # still running when Pause is clicked: at full speed the compiled
        # rule reaches its pause at t_max = 10 000 in about a second
        page.get_by_role("button", name="Run").click()
        assert wait_until(lambda: shown_step(page) > 200)
        page.get_by_role("button", name="Pause").click()
        assert wait_until(lambda: not app.session.running)

        page.get_by_role("button", name="Extend last segment").click()
        assert wait_until(lambda: app.session.learner.extended)
        assert wait_until(lambda: "last segment extended" in page.inner_text("body"))
        assert wait_until(lambda: app.scene.urdf_model is app.session.learner.world.arm.urdf)

        path = tmp_path / "app.png"
        page.screenshot(path=str(path))
        assert path.stat().st_size > 20_000
        page.close()
    finally:
        app.close()
