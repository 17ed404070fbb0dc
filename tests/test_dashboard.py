"""The visualiser as a training dashboard (issue 14's eleven points), in a real headless Chromium.

One app and one page for the module (a page takes seconds to load in software WebGL); each test
leaves the app paused at a fresh network. Skips locally without Chromium or Playwright and says
how to install them; fails in CI (CI=true). With VMC_DASHBOARD_SHOTS=<folder> the screenshot test
saves docs/dashboard-1400x850.png and docs/dashboard-1920x1080.png there:

    VMC_DASHBOARD_SHOTS=docs python -m pytest tests/test_dashboard.py -k screenshots
"""

from __future__ import annotations

import os
import re
import time
from pathlib import Path

import numpy as np
import pytest

from app import App
from app.error_plot import plot_spec
from app.framing import VIEW_DIRECTION, framing, in_view
from app.commands.run import DEMO_SPEED
from helpers import click, reset_app, wait_until
from test_browser import CHROMIUM, FLAGS, need_browser

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def app():
    app = App(port=0, environment_map=False)
    yield app
    app.close()


@pytest.fixture(scope="module")
def page(app):
    need_browser()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=FLAGS, headless=True)
        page = browser.new_page(viewport={"width": 1400, "height": 850})
        page.goto(f"http://127.0.0.1:{app.port}")
        # Point 10: a loading notice from the start, gone once the page's 3-D view is up.
        page.get_by_text("Loading the 3-D scene").wait_for(timeout=60_000)
        page.get_by_text("Loading the 3-D scene").wait_for(state="hidden", timeout=60_000)
        page.get_by_role("button", name="Step").wait_for(timeout=60_000)
        yield page
        browser.close()


@pytest.fixture(autouse=True)
def fresh(app):
    yield
    reset_app(app)


def tab(page, name: str) -> None:
    page.get_by_role("tab", name=name).click()


def shown(page, text: str, timeout: float = 15.0) -> bool:
    return wait_until(lambda: text in page.inner_text("body"), timeout)


def test_page_answers_clicks_once_the_notice_is_gone(app, page):
    t = app.session.learner.t
    page.get_by_role("button", name="Step").click()
    assert wait_until(lambda: app.session.learner.t == t + 1, 10)
    assert shown(page, f"step {t + 1} of 10000")


def test_learn_tab_holds_run_and_the_whole_plot_at_1400x850(app, page):
    tab(page, "Learn")
    height = page.viewport_size["height"]
    run = page.get_by_role("button", name="Run").bounding_box()
    plot = page.locator(".uplot").first.bounding_box()  # the chart with its legend
    assert run and plot and run["y"] + run["height"] <= height
    assert plot["y"] >= 0 and plot["y"] + plot["height"] <= height, plot
    # uPlot draws the axis titles on its canvas: check what it is given.
    assert [a["label"] for a in app.panel.learn.plot.axes] == ["learning step t", "mean error (length units)"]
    # Schedules is a tab of its own, not open: its sliders are not on the first screen.
    assert not page.get_by_text("Input step size ε initial").is_visible()


def test_every_control_has_a_hint(app):
    handles = [h for h in app.server.gui._gui_input_handle_from_uuid.values()
               if h is not app.panel.top.progress_bar]  # a display, not a control
    assert len(handles) >= 35 and set(map(id, app.panel.controls)) <= set(map(id, handles))
    missing = [h.label for h in handles if not (getattr(h, "hint", None) or "").strip()]
    assert not missing, missing
    labels = {h.label for h in handles}
    assert {"Input step size ε initial", "Output neighbourhood σ′ final", "Run length t_max",
            "Speed (steps/s)"} <= labels


def test_run_pauses_at_t_max_and_keeps_going_on_request(app, page):
    app.panel.schedules.t_max.value = 400
    page.get_by_role("button", name="Run").click()
    assert wait_until(lambda: not app.session.running and app.session.learner.t == 400, 60)
    assert shown(page, "step 400 of 400")
    assert shown(page, "Run keeps going")
    spec = plot_spec(app.session.snapshot())
    assert spec["scales"]["x"]["range"] == [0, 400]  # the plot spans the run
    page.get_by_role("button", name="Run").click()  # past t_max: on until Pause
    assert wait_until(lambda: app.session.learner.t > 600, 60)
    page.get_by_role("button", name="Pause").click()
    assert wait_until(lambda: not app.session.running)
    assert plot_spec(app.session.snapshot())["scales"]["x"]["range"][1] > 400  # past t_max, the plot widens


def test_steps_per_second_readout_matches_the_learner_3_s_after_a_start(app, page):
    # Measured past t_max, where the schedules hold their final values: the compiled rule reaches
    # t_max = 10 000 within a second at full speed, and a t_max far off would keep ε and σ at their
    # initial values for thousands of steps (where A_r grows without bound, in the NumPy rule as well).
    app.session.set_speed(None)
    app.panel.learn.run()  # start the learner process once and train to t_max, then measure a fresh start
    assert wait_until(lambda: app.session.learner.t >= 10_000 and not app.session.running, 120)
    try:
        page.get_by_role("button", name="Run").click()
        assert wait_until(lambda: app.session.running, 5)
        start = time.monotonic()
        samples = []
        while time.monotonic() - start < 3.0:
            samples.append((time.monotonic(), app.session.learner.t))
            time.sleep(0.05)
        # The readout as the panel sends it (the page shows it within a push or two).
        app.push()
        line = app.panel.top.progress.content
        assert shown(page, "steps/s")
    finally:
        app.session.pause()
        app.session.set_speed(DEMO_SPEED)
    assert re.search(r"([\d,]+) steps/s", line), line
    shown_rate = float(re.search(r"([\d,]+) steps/s", line).group(1).replace(",", ""))
    # The learner's true rate over the last 1.5 s (what the readout averages over).
    (t0, n0), (t1, n1) = next(s for s in samples if s[0] >= samples[-1][0] - 1.5), samples[-1]
    true_rate = (n1 - n0) / (t1 - t0)
    assert true_rate > 0 and abs(shown_rate - true_rate) <= 0.25 * true_rate, (shown_rate, true_rate)


def test_plot_legend_lists_the_series_that_exist(app, page):
    legend = lambda: page.locator(".u-legend").first.inner_text()  # noqa: E731
    assert wait_until(lambda: "after the gross move" in legend() and "t_max = 10000" in legend())
    assert "segment extended" not in legend() and "--" not in legend()
    assert "book (Fig. 11.7), 2 corrections" in legend() and "after 2 corrections" in legend()
    app.session.step(100)
    page.get_by_role("button", name="Extend last segment").click()
    app.session.step(100)
    page.get_by_role("button", name="Restore segment").click()
    assert wait_until(lambda: "segment extended" in legend() and "segment restored" in legend())
    spec = plot_spec(app.session.snapshot())
    lo, hi = spec["scales"]["y"]["range"]
    gross = spec["data"][1][np.isfinite(spec["data"][1])]
    assert hi == 10 ** np.ceil(np.log10(gross.max()))  # a labelled top decade
    # An extension and a restoring at the same step: a ring and a dot inside it, both drawn.
    ring, dot = (s for s in spec["series"] if s["label"] in ("segment extended", "segment restored"))
    assert ring["points"]["size"] > dot["points"]["size"] + 4


def test_extend_and_restore_are_enabled_only_when_they_do_something(app, page):
    tab(page, "Learn")
    restore = page.get_by_role("button", name="Restore segment")
    extend = page.get_by_role("button", name="Extend last segment")
    assert wait_until(restore.is_disabled) and extend.is_enabled()
    extend.click()
    assert wait_until(restore.is_enabled) and wait_until(extend.is_disabled)
    assert shown(page, "last segment extended")
    restore.click()
    assert wait_until(restore.is_disabled)


def test_typed_target_shows_reach_feedback_beside_it_and_in_the_message_line(app, page):
    app.session.step(300)
    tab(page, "Reach")
    row = page.locator("div").filter(has=page.locator("label", has_text="Target x, y, z")) \
        .filter(has=page.locator("input")).last
    fields = row.locator("input")
    for field, value in zip((fields.nth(0), fields.nth(1), fields.nth(2)), ("0.35", "0.1", "0.1")):
        field.fill(value)
        field.press("Enter")
    assert wait_until(lambda: app.session.snapshot().reach is not None
                      and np.allclose(app.session.snapshot().reach.target, (0.35, 0.1, 0.1)), 10)
    reach = app.session.snapshot().reach
    assert wait_until(lambda: app.scene.reach_label.visible and f"winner {reach.winner}" in app.scene.reach_label.text)
    assert shown(page, f"Reaching: Winner node {reach.winner}")
    np.testing.assert_allclose(app.panel.reach.drag.position, (0.35, 0.1, 0.1))  # the gizmo follows
    # The mode is cleared by Run (the arm shows its learning moves again).
    tab(page, "Learn")
    page.get_by_role("button", name="Run").click()
    assert wait_until(lambda: app.session.snapshot().reach is None and not app.panel.reach.reach_toggle.value)
    app.push()
    assert not app.scene.reach_label.visible


def test_reach_mode_is_cleared_by_a_new_robot_and_a_reload(app, page):
    app.panel.reach.reach_to((0.3, 0.0, 0.1))
    app.panel.learn.robot.value = "arm5"
    assert not app.panel.reach.reach_toggle.value and app.session.snapshot().reach is None
    app.panel.learn.robot.value = "arm3"
    app.panel.reach.reach_to((0.3, 0.0, 0.1))
    page.reload()
    page.get_by_role("button", name="Step").wait_for(timeout=60_000)
    assert wait_until(lambda: not app.panel.reach.reach_toggle.value, 30)


def test_image_planes_do_not_hide_the_work_space_nor_the_gizmo(app):
    for frustum, backdrop in zip(app.scene.frustums, app.scene.backdrops):
        assert frustum.image is None  # no opaque picture in the frustum
        assert backdrop.opacity is not None and backdrop.opacity < 0.5
    drag = app.panel.reach.drag
    assert drag.depth_test is False and drag.fixed and drag.scale >= 100  # over everything, ~120 px on screen
    # A drag beyond the work space grown by a tenth is held at that edge, and the gizmo put there.
    ws = app.session.learner.config.workspace
    app.panel.reach._dragged((ws.high[0] + 1.0, 0.0, ws.high[2] + 1.0), "end")
    held = app.session.snapshot().reach_target
    np.testing.assert_allclose(held, (ws.high[0] + 0.1 * ws.length, 0.0, ws.high[2] + 0.1 * ws.length))
    np.testing.assert_allclose(drag.position, held)


@pytest.mark.parametrize("aspect", [0.6, 1.0, 1.6, 2.6])
def test_default_view_frames_the_scene_and_both_image_planes(app, aspect):
    fov = np.radians(50.0)
    points = app.scene.framed_points()  # the arm as drawn, the box, both cameras and image planes
    eye, centre = framing(points, aspect, fov, app.scene.view_direction)
    assert in_view(points, eye, centre, aspect, fov).all()
    # The view is the tightest: 10 % closer, something would be cut off.
    closer = centre + 0.9 * (eye - centre)
    assert not in_view(points, closer, centre, aspect, fov).all()
    # Neither camera's image plane is seen edge-on: its normal is within 65° of the view.
    view = -VIEW_DIRECTION / np.linalg.norm(VIEW_DIRECTION)
    for cam in app.session.learner.world.cameras.cameras:
        normal = cam.T_world_camera_opencv[:3, 2]
        assert abs(view @ normal) > np.cos(np.radians(65))


def test_nudge_leaves_the_old_pose_drawn_faintly(app, page):
    tab(page, "Cameras")
    page.get_by_role("button", name="Nudge camera 2").click()
    assert wait_until(lambda: app.session.snapshot().cameras_moved)
    app.push()
    assert app.scene.ghosts[1].visible and not app.scene.ghosts[0].visible
    home = app.scene.home_cameras.cameras[1].T_world_camera_opencv[:3, 3]
    np.testing.assert_allclose(app.scene.ghosts[1].position, home)
    assert wait_until(page.get_by_role("button", name="Restore cameras").is_enabled)
    page.get_by_role("button", name="Restore cameras").click()
    assert wait_until(lambda: not app.session.snapshot().cameras_moved)
    app.push()
    assert not app.scene.ghosts[1].visible
    tab(page, "Learn")


def test_panel_sits_beside_the_scene_on_a_narrow_window(page):
    page.set_viewport_size({"width": 900, "height": 700})
    try:
        canvas = page.locator("canvas").first.bounding_box()
        run = page.get_by_role("button", name="Run").bounding_box()
        assert canvas and run and canvas["x"] + canvas["width"] <= run["x"] + 1  # docked, not floating over it
        assert canvas["width"] >= 400
    finally:
        page.set_viewport_size({"width": 1400, "height": 850})


def test_screenshots(app, page, tmp_path):
    """docs/dashboard-1400x850.png and docs/dashboard-1920x1080.png (VMC_DASHBOARD_SHOTS sets the folder)."""
    folder = Path(os.environ.get("VMC_DASHBOARD_SHOTS", "")) if os.environ.get("VMC_DASHBOARD_SHOTS") else None
    app.session.step(3000)
    app.panel.reach.reach_to((0.38, -0.12, 0.1))
    app.push()
    page.add_style_tag(content=".mantine-Notifications-root { display: none !important; }")
    for width, height in ((1400, 850), (1920, 1080)):
        page.set_viewport_size({"width": width, "height": height})
        assert shown(page, "step 3000 of 10000")
        time.sleep(2.0)  # the software renderer needs a few frames
        target = (folder or tmp_path) / f"dashboard-{width}x{height}.png"
        target.parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(target), timeout=120_000)
        assert target.stat().st_size > 50_000
    page.set_viewport_size({"width": 1400, "height": 850})
