"""A recording anyone can replay (app/recording.py): `--record FILE` writes the run's 3-D scene as a
.viser file, which plays in viser's own client from a plain static file server — no Python — with
the arm moving; a .html recording is one self-contained page."""

from __future__ import annotations

import io
import shutil
import subprocess
import sys
import time
from pathlib import Path

import msgspec
import numpy as np
import pytest
import zstandard

from app import App
from helpers import wait_until
from test_browser import CHROMIUM, FLAGS, need_browser

pytestmark = pytest.mark.browser


def decode(data: bytes) -> dict:
    """A .viser file's contents: {"durationSeconds", "messages": [(time, message), ...], ...}."""
    inner = zstandard.ZstdDecompressor().decompressobj().decompress(data[8:])
    length = int.from_bytes(inner[:8], "little")
    return msgspec.msgpack.decode(inner[8:8 + length])


def record(tmp_path: Path, name: str) -> Path:
    """Run the app for a few seconds with `record=` and close it: the recording file."""
    path = tmp_path / name
    app = App(port=0, environment_map=False, shadows=False, record=str(path), speed=300.0)
    try:
        assert app.recorder.active
        app.session.run()
        assert wait_until(lambda: app.session.learner.t > 300, 90)
        time.sleep(2.0)  # frames of the arm moving, at the push loop's 10 Hz
        app.session.pause()
    finally:
        app.close()  # writes the file
    assert path.is_file()
    return path


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    return record(tmp_path_factory.mktemp("rec"), "run.viser")


def test_the_recording_holds_the_arm_and_the_lattice_views_as_they_moved(recording):
    contents = decode(recording.read_bytes())
    assert contents["durationSeconds"] > 1.0
    times = {}
    for t, message in contents["messages"]:
        name = message.get("name", "")
        times.setdefault(name.split("/")[1] if name.count("/") else name, set()).add(round(t, 2))
    assert len(times.get("robot", ())) >= 5  # the arm's joints, posed anew frame after frame
    assert len(times.get("camera1", ())) >= 5  # the lattice on camera 1's image plane, redrawn
    assert len(times.get("caption", ())) >= 1  # where the run was, for the replay


def test_a_recording_replays_in_chromium_from_a_static_file_server(recording, tmp_path):
    need_browser()
    from playwright.sync_api import sync_playwright

    site = tmp_path / "site"
    build = Path(sys.executable).with_name("viser-build-client")
    subprocess.run([str(build), "--out-dir", str(site)], check=True, capture_output=True, timeout=120)
    shutil.copy(recording, site / "run.viser")
    server = subprocess.Popen([sys.executable, "-m", "http.server", "0", "--bind", "127.0.0.1", "-d", str(site)],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        line = server.stdout.readline()  # "Serving HTTP on 127.0.0.1 port N ..."
        port = int(line.split(" port ")[1].split()[0])
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=FLAGS, headless=True)
            try:
                page = browser.new_page(viewport={"width": 1000, "height": 700})
                page.goto(f"http://127.0.0.1:{port}/?playbackPath=run.viser")
                page.locator("canvas").first.wait_for(timeout=60_000)
                page.locator(".mantine-Slider-root").first.wait_for(timeout=60_000)  # the player's time slider
                clock = page.locator("input").first  # the player's time, in seconds
                assert wait_until(lambda: float(clock.input_value() or 0) > 0, 60)  # it plays
                page.add_style_tag(content=".mantine-Notifications-root { display: none !important; }")
                canvas = page.locator("canvas").first
                shots = []
                deadline = time.monotonic() + 60
                while len(shots) < 2 and time.monotonic() < deadline:
                    time.sleep(1.2)
                    shots.append(np.asarray(_png(canvas.screenshot()), float))
                    if len(shots) == 2 and np.abs(shots[0] - shots[1]).mean() < 0.5:
                        shots.pop(0)  # the player may not have started yet: look again
                assert len(shots) == 2 and shots[0].std() > 5  # a scene, not a blank canvas
                assert np.abs(shots[0] - shots[1]).mean() >= 0.5  # the arm and the views moved
            finally:
                browser.close()
    finally:
        server.terminate()
        server.wait(timeout=10)


def _png(data: bytes):
    from PIL import Image

    return Image.open(io.BytesIO(data)).convert("RGB")


def test_a_html_recording_is_one_page_with_the_player_inside(tmp_path):
    path = record(tmp_path, "run.html")
    text = path.read_text()
    assert text.lstrip().lower().startswith("<!doctype html") and "__VISER_EMBED_DATA__" in text


def test_the_record_button_sends_the_recording_to_the_browser(tmp_path):
    need_browser()
    from playwright.sync_api import sync_playwright

    from test_browser_show import open_page

    app = App(port=0, environment_map=False, shadows=False)
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=FLAGS, headless=True)
            try:
                page = open_page(browser, app)
                page.get_by_role("tab", name="Cameras").click()
                page.get_by_text("Record the scene").click()  # open the folder (it may start closed)
                record = page.get_by_role("button", name="Record", exact=True)
                if not record.is_visible():
                    page.get_by_text("Record the scene").click()
                record.click()
                assert wait_until(lambda: app.recorder.active, 20)
                app.session.run()  # something moves: frames, and the recording's clock with them
                assert wait_until(lambda: app.session.learner.t > 100, 60)
                assert wait_until(lambda: "● recording" in page.inner_text("body"), 20)
                time.sleep(1.5)
                app.session.pause()
                with page.expect_download(timeout=60_000) as download:
                    page.get_by_role("button", name="Stop recording").click()
                data = open(download.value.path(), "rb").read()
                assert download.value.suggested_filename.endswith(".viser")
                assert decode(data)["durationSeconds"] > 0.5
                assert wait_until(lambda: "sent to your browser" in page.inner_text("body"), 20)
            finally:
                browser.close()
    finally:
        app.close()
