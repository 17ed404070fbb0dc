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


def _input(page, label: str):
    """The input (or inputs, for a vector) of the viser control labelled `label`."""
    return page.locator(f"xpath=//label[text()='{label}']/ancestor::div[2]//input")


def test_a_refused_input_shows_the_value_in_force_again(browser, tmp_path):
    """Typed into the page: a 300-character map name and a camera move of 1e308 are refused in one
    line, and each box shows the value in force again, which Save and Nudge then use (the name box
    once kept the refused text while Save overwrote the map of the name before it)."""
    app = App(port=0, environment_map=False, maps_dir=str(tmp_path / "maps"))
    try:
        page = open_app(browser, app)
        page.get_by_role("tab", name="Maps").click()
        name = _input(page, "Map name")
        name.fill("n" * 300)
        assert wait_until(lambda: name.input_value() == "my-map")
        assert wait_until(lambda: "'Map name' takes at most 200 characters, got 300" in page.inner_text("body"))
        page.get_by_role("button", name="Save map").click()
        assert wait_until(lambda: (tmp_path / "maps" / "my-map.npz").is_file())
        page.get_by_role("tab", name="Cameras").click()
        move = _input(page, "Move dx, dy, dz").first
        move.fill("1e308")
        move.press("Enter")
        assert wait_until(lambda: "'Move dx, dy, dz' takes numbers in" in page.inner_text("body"))
        assert wait_until(lambda: move.input_value() == "0.02") and app.panel.cameras.nudge_shift.value[0] == 0.02
        page.get_by_role("button", name="Nudge camera 2").click()
        assert wait_until(lambda: app.session.snapshot().cameras_moved)  # by the 0.02 in force
        page.close()
    finally:
        app.close()
