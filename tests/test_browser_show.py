"""Issue 21, a live show, end to end in a real headless Chromium: a pace a person can watch, every
action answered, views that fit, the plot as TensorBoard users expect, a responsive page.

One app (at its default, demo pace) and one page for most of the module (a page takes seconds to
load in software WebGL); each test leaves the app paused at a fresh network. Nothing here depends
on how fast the machine is: the pace bounds the learner's speed from above, and every wait for it
to get somewhere has a generous timeout. The presenter and audience (control token) and the
recording have modules of their own (tests/test_browser_audience.py, tests/test_browser_recording.py).
"""

from __future__ import annotations

import re
import time

import numpy as np
import pytest

from app import App
from app.commands.run import DEMO_SPEED
from app.framing import in_view
from helpers import reset_app, wait_until
from test_browser import browser  # noqa: F401 (the module's Chromium)

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def app():
    app = App(port=0, environment_map=False, shadows=False)  # the default pace: demo
    yield app
    app.close()


def open_page(browser, app, width: int = 1400, height: int = 850):
    """A page of the app, once its loading notice has come and gone (its view framed)."""
    page = browser.new_page(viewport={"width": width, "height": height}, accept_downloads=True)
    page.goto(f"http://127.0.0.1:{app.port}")
    page.get_by_text("Loading the 3-D scene").wait_for(timeout=90_000)
    page.get_by_text("Loading the 3-D scene").wait_for(state="hidden", timeout=90_000)
    return page


@pytest.fixture(scope="module")
def page(app, browser):
    page = open_page(browser, app)
    yield page
    page.close()


@pytest.fixture(autouse=True)
def fresh(app):
    yield
    app.session.set_speed(DEMO_SPEED)
    app.session.reset(robot="arm3", seed=0)
    reset_app(app)


def body(page) -> str:
    return page.inner_text("body")


def shown(page, text: str, timeout: float = 20.0) -> bool:
    return wait_until(lambda: text in body(page), timeout)


def tab(page, name: str) -> None:
    page.get_by_role("tab", name=name).click()


def field(page, label: str, index: int = 0):
    """The `index`-th input of the panel row labelled `label` (viser's inputs are not tied to their labels)."""
    row = page.locator("div").filter(has=page.locator("label", has_text=label)).filter(has=page.locator("input")).last
    return row.locator("input").nth(index)


def this_client(app):
    """The page's client (the module's page is the only one connected then)."""
    clients = app.server.get_clients()
    assert wait_until(lambda: len(app.server.get_clients()) >= 1, 10)
    return max(app.server.get_clients().values(), key=lambda c: c.client_id) if clients else None


# --- 1. a pace to watch ----------------------------------------------------------------------------


def test_five_seconds_after_run_at_the_default_pace_the_step_is_between_50_and_9000_and_moving(app, page):
    assert app.session.snapshot().speed == pytest.approx(DEMO_SPEED)  # the default: the book in a minute
    tab(page, "Learn")
    page.get_by_role("button", name="Run").click()
    # Five seconds of learning (counted from the first step: the learner process and numba's cache
    # take a moment to start, longer on a busy machine). The pace bounds the step from above
    # (5 s × 178 steps/s ≈ 890); 50 is a seventeenth of it.
    assert wait_until(lambda: app.session.learner.t > 0, 60)
    time.sleep(5.0)
    t = app.session.learner.t
    assert 50 <= t <= 9000, t
    assert app.session.running and wait_until(lambda: app.session.learner.t > t, 30)  # still moving
    assert shown(page, "steps/s") and shown(page, "left")  # the rate and the time left are in sight


def test_max_is_one_click_away_and_demo_is_marked(app, page):
    tab(page, "Learn")
    marks = page.locator(".mantine-Slider-markLabel")
    assert wait_until(lambda: "demo" in marks.all_inner_texts() and "max" in marks.all_inner_texts(), 10)
    track = page.locator(".mantine-Slider-track").first.bounding_box()  # the speed slider's, the Learn tab's first

    def click_at(share: float) -> None:
        page.mouse.click(track["x"] + share * track["width"], track["y"] + track["height"] / 2)

    click_at(1.0)  # the right end, "max": one click
    assert wait_until(lambda: app.session.snapshot().speed is None, 10)
    assert shown(page, "speed max (as fast as the learner goes)")
    click_at(2.25 / 4)  # the "demo" mark
    assert wait_until(lambda: app.session.snapshot().speed == pytest.approx(DEMO_SPEED), 10)


def test_reproduce_the_book_keeps_the_chosen_speed_and_the_extension_is_seen_while_it_runs(app, page):
    app.session.set_speed(1000.0)  # a chosen pace (the demo pace takes 40 s to the extension)
    tab(page, "Learn")
    page.get_by_role("button", name="Reproduce the book").click()
    assert wait_until(lambda: app.session.snapshot().book, 10)
    assert app.session.snapshot().speed == 1000.0
    assert shown(page, "reproducing the book at 1,000 steps/s")
    # The extension at 7000 comes while the run still goes: the learner is paced, 3000 steps
    # from 7000 to the end take at least 3 s at this speed.
    assert wait_until(lambda: (7000, "extend") in app.session.snapshot().marks, 120)
    snap = app.session.snapshot()
    assert snap.running and snap.t < 10_000 and snap.extended
    legend = page.locator(".u-legend").first
    assert wait_until(lambda: "segment extended" in legend.inner_text(), 20)
    assert wait_until(lambda: not app.session.running, 120)
    assert "book run done" in app.session.snapshot().message


def test_at_t_max_a_mark_is_in_sight_and_past_it_the_x_axis_grows_in_steps(app, page):
    tab(page, "Learn")
    app.panel.schedules.t_max.value = 400
    page.get_by_role("button", name="Run").click()
    assert wait_until(lambda: not app.session.running and app.session.learner.t == 400, 60)
    page.get_by_role("button", name="Extend last segment").click()
    assert shown(page, "last segment extended by 0.05 (7.8 % of the arm's reach) at step 400")
    assert shown(page, "Run to watch it re-learn")  # pressed at t_max, the run stays paused and says so

    def x_max() -> float:
        return page.evaluate("Object.values(window.__viserTestpoints.uplots)[0].chart.scales.x.max")

    assert wait_until(lambda: x_max() == 600, 20)  # the ring at 400 is not on the right edge
    page.get_by_role("button", name="Run").click()  # past t_max: on until Pause, the axis grows in steps
    assert wait_until(lambda: app.session.learner.t > 620, 60)
    assert wait_until(lambda: x_max() in (800.0, 1000.0), 20)
    page.get_by_role("button", name="Pause").click()
    assert wait_until(lambda: not app.session.running)


# --- 2. every action answered ----------------------------------------------------------------------


def test_every_action_is_answered_in_the_message_line(app, page):
    tab(page, "Learn")
    page.get_by_role("button", name="Step").click()
    assert shown(page, "one learning step: now at step 1")
    page.get_by_role("button", name="Extend last segment").click()
    assert shown(page, "last segment extended by 0.05")
    page.get_by_role("button", name="Restore segment").click()
    assert shown(page, "last segment restored to its length at step 1")
    tab(page, "Cameras")
    page.get_by_role("button", name="Nudge camera 2").click()
    assert shown(page, "camera 2 moved by")
    page.get_by_role("button", name="Restore cameras").click()
    assert shown(page, "cameras restored")
    tab(page, "Learn")


def test_the_tabs_and_buttons_stay_put_as_the_message_line_changes(app, page):
    tab(page, "Learn")
    run = page.get_by_role("button", name="Run")
    before = run.bounding_box()["y"]
    app.panel.error = "x " * 400  # a message far longer than the line
    assert shown(page, "⚠ x x x")
    long = run.bounding_box()["y"]
    app.panel.error = ""
    app.panel.say("short")
    assert shown(page, "short")
    assert before == long == run.bounding_box()["y"]


def test_refused_values_are_never_applied_and_the_field_shows_the_value_in_force(app, page):
    tab(page, "Schedules")
    t_max = field(page, "Run length t_max")
    t_max.fill("0")
    t_max.press("Enter")
    assert shown(page, "⚠ refused a client's input: 'Run length t_max'")
    assert wait_until(lambda: t_max.input_value().replace(",", "") == "10000", 10)  # the value in force
    t_max.press("Tab")  # leaving the field sends nothing new: t_max is still 10 000
    time.sleep(1.0)
    assert app.session.snapshot().schedules.end_step == 10_000
    tab(page, "Learn")
    seed = field(page, "Seed")
    seed.fill("-5")
    assert wait_until(lambda: seed.input_value() == "0", 10)
    assert app.session.seed == 0
    tab(page, "Reach")  # a typed target beyond the work space grown by a tenth
    x = field(page, "Target x, y, z", 0)
    x.fill("1.5")
    x.press("Enter")
    assert shown(page, "a target must lie within the work space grown by a tenth")
    assert wait_until(lambda: abs(float(x.input_value()) - 1.5) > 1e-6, 10)  # the target in force again
    assert "not seen by both cameras" not in body(page)  # the message line and the Reach tab agree
    tab(page, "Learn")


def test_trace_the_diagonal_moves_the_arm_along_it(app, page):
    app.session.step(500)
    tab(page, "Reach")
    page.get_by_role("button", name="Trace the diagonal").click()
    assert shown(page, "tracing the work space's diagonal")
    drawn, points = [], []
    arm = app.session.learner.world.arm
    end = time.monotonic() + 4.0
    while time.monotonic() < end:  # the push loop draws a point of the path every frame
        snap = app.session.snapshot()
        if snap.trace_point is not None:
            points.append(snap.trace_point)
            drawn.append(app.scene.visual.get_transform(arm.ee_link, arm.root_link)[:3, 3].copy())
        time.sleep(0.25)
    assert len(set(points)) >= 4 and points == sorted(points)  # along the path, in order
    spread = np.ptp(np.array(drawn), axis=0)
    assert np.linalg.norm(spread) > 0.1  # the drawn arm went along, not straight to the end
    tab(page, "Learn")


def test_an_extension_is_drawn_on_the_arm(app, page):
    app.session.step(50)
    app.session.extend()
    assert wait_until(lambda: app.scene.extension.visible, 10)
    a, b = np.asarray(app.scene.extension.points[0], float)
    assert np.linalg.norm(b - a) == pytest.approx(0.05, abs=1e-5)  # from the old tip to the new one


# --- 3. views that fit the robot -------------------------------------------------------------------


def framed(app, client) -> bool:
    camera = client.camera
    return bool(in_view(app.scene.framed_points(), np.asarray(camera.position), np.asarray(camera.look_at),
                        camera.aspect, camera.fov).all())


def test_the_first_view_shows_everything_and_fit_brings_it_back(app, page):
    client = this_client(app)
    assert framed(app, client)  # the arm, the box, both cameras and image planes, nothing cut off
    client.camera.position = tuple(np.asarray(client.camera.look_at) + 0.05)  # the user goes close
    assert wait_until(lambda: not framed(app, client), 10)
    tab(page, "Cameras")
    page.get_by_role("button", name="Fit the view").click()
    assert wait_until(lambda: framed(app, client), 10)
    tab(page, "Learn")


def test_labels_never_cover_the_arm_and_the_gizmo_is_large(app):
    labels = [app.scene.box_label, *app.scene.camera_labels]
    assert all(label.depth_test for label in labels)  # hidden where the arm stands in front of them
    drag = app.panel.reach.drag
    assert drag.fixed and drag.scale >= 100  # about 120 px on the screen, whatever the distance


# --- 4. the plot ----------------------------------------------------------------------------------


def test_the_plot_has_log_ticks_the_book_line_a_previous_run_and_downloads(app, page, tmp_path):
    app.session.step(300)
    app.push()
    ticks = lambda: page.evaluate(  # noqa: E731 - the y-axis' labels as uPlot drew them
        "Object.values(window.__viserTestpoints.uplots)[0].chart.axes[1]._values || []")
    assert wait_until(lambda: any("10⁻" in str(v) for v in ticks()) or "0.01" in ticks(), 20)
    assert "0" not in ticks()  # uPlot's own labels printed 10⁻⁴ as "0"
    legend = page.locator(".u-legend").first
    assert wait_until(lambda: "book (Fig. 11.7), 2 corrections" in legend.inner_text(), 20)
    # a new seed: the run before stays as a faint series
    app.panel.learn.seed.value = 5
    assert wait_until(lambda: "before: arm3, seed 0 (1 correction)" in legend.inner_text(), 20)
    tab(page, "Learn")
    with page.expect_download(timeout=30_000) as download:
        page.get_by_role("button", name="curve.csv").click()
    text = open(download.value.path()).read()
    assert "step,after_gross_move,after_1_correction,after_2_corrections,event" in text
    with page.expect_download(timeout=30_000) as download:
        page.get_by_role("button", name="plot.png").click()
    assert open(download.value.path(), "rb").read(8) == b"\x89PNG\r\n\x1a\n"


def test_the_book_line_is_drawn_only_for_the_book_arm_in_its_scene(app):
    app.session.step(10)
    assert any("book" in s["label"] for s in app.panel.learn.plot.series)
    so100 = next((r for r in app.session.robots if r == "so100"), None)
    if so100 is None:
        pytest.skip("the robots extra (example-robot-data) is not installed")
    app.session.reset(robot=so100)
    app.push()
    assert not any("book" in s["label"] for s in app.panel.learn.plot.series)


# --- 7. responsive --------------------------------------------------------------------------------


@pytest.mark.parametrize("width, height", [(1920, 1080), (900, 700)])
def test_the_page_uses_a_large_window_and_a_narrow_one_shows_the_whole_scene(app, browser, width, height):
    page = open_page(browser, app, width, height)
    try:
        client = this_client(app)
        canvas = page.evaluate("document.querySelector('canvas').getBoundingClientRect().width")
        panel = width - canvas
        if width >= 1900:
            assert panel >= 500  # a wider panel, and a taller plot in it
            plot = page.locator(".uplot").first.bounding_box()
            assert plot["height"] >= 300
        else:
            assert canvas >= 480 and panel <= 420
        assert wait_until(lambda: framed(app, client), 10)  # the scene is whole
    finally:
        page.close()


# --- screenshots ------------------------------------------------------------------------------------


SHOT_ROBOTS = ["arm3", "panda", "so100"]


@pytest.mark.parametrize("robot", SHOT_ROBOTS)
def test_screenshots(browser, robot, tmp_path):  # noqa: F811
    """docs/show/{robot}-{W}x{H}.png at 1400×850 and 1920×1080 (and 900×700 for arm3), after 3000
    steps, reaching for a target, the last segment extended: `VMC_SHOW_SHOTS=docs/show python -m pytest
    tests/test_browser_show.py -k screenshots`."""
    import os
    from pathlib import Path

    from vmc.world.gallery import available

    if robot != "arm3" and not os.environ.get("VMC_SHOW_SHOTS"):
        # The gallery's arms in the page are tests/test_browser_robots.py's; their pictures for the
        # docs cost a minute and a half of software rendering: taken when asked for.
        pytest.skip("the gallery robots' screenshots are taken with VMC_SHOW_SHOTS=DIR")
    if robot != "arm3" and robot not in {r.name for r in available()}:
        pytest.skip("the robots extra (example-robot-data) is not installed")
    folder = Path(os.environ["VMC_SHOW_SHOTS"]) if os.environ.get("VMC_SHOW_SHOTS") else tmp_path
    folder.mkdir(parents=True, exist_ok=True)
    shot_app = App(port=0, robot=robot, environment_map=False, shadows=True)
    try:
        shot_app.session.step(3000)
        shot_app.session.extend()
        sizes = [(1400, 850), (1920, 1080)] + [(900, 700)] * (robot == "arm3")
        for width, height in sizes:
            page = open_page(browser, shot_app, width, height)
            try:
                ws = shot_app.session.learner.config.workspace
                shot_app.panel.reach.reach_to(tuple(0.35 * np.asarray(ws.low) + 0.65 * np.asarray(ws.high)))
                shot_app.push()
                page.add_style_tag(content=".mantine-Notifications-root { display: none !important; }")
                assert shown(page, "Reaching: Winner node")
                time.sleep(2.5)  # the software renderer needs a few frames
                target = folder / f"{robot}-{width}x{height}.png"
                page.screenshot(path=str(target), timeout=120_000)
                assert target.stat().st_size > 50_000
            finally:
                page.close()
    finally:
        shot_app.close()
