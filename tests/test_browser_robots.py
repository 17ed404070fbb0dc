"""Gallery robots in the live app, end to end in headless Chromium: drawn from their meshes, posed
with every joint, learning, extending (a flange arm mounts a tool), Pause and Run again.

The server side is checked for what the scene holds (the arm's meshes, where its end effector is
drawn); a screenshot of each goes to docs/robots/ when VMC_ROBOT_SCREENSHOTS=1:

    VMC_ROBOT_SCREENSHOTS=1 python -m pytest -m browser tests/test_browser_robots.py
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

from app import App
from helpers import wait_until
from test_browser import browser, shown_step  # noqa: F401 (the browser fixture)
from vmc.world.gallery import available
from vmc.world.urdf import TOOL_LINK_SUFFIX

pytestmark = [pytest.mark.browser, pytest.mark.slow,
              pytest.mark.skipif(not available(), reason="example-robot-data (the robots extra) is not installed")]

DOCS = Path(__file__).resolve().parents[1] / "docs" / "robots"


def open_app(browser, app, width: int, height: int):  # noqa: F811
    """The page, once its panel is there: a robot's meshes (megabytes) come first, so allow time."""
    page = browser.new_page(viewport={"width": width, "height": height})
    page.goto(f"http://127.0.0.1:{app.port}")
    page.get_by_role("button", name="Step").wait_for(timeout=90_000)
    page.wait_for_function("!document.body.innerText.includes('Connecting...')", timeout=90_000)
    return page


def press(page, name: str) -> None:
    """Click a panel button: a DOM click event, without waiting for the busy software renderer to
    let the page settle (Playwright's click waits for that, for seconds, with megabytes of meshes)."""
    page.get_by_role("button", name=name).dispatch_event("click")


def _drawn_and_posed(app, fingers: bool):
    """The robot's meshes are in the scene, and after 300 steps the drawn end effector is where the
    arm model puts it; returns the arm."""
    arm = app.session.learner.world.arm
    # the meshes are in the scene: one viser mesh (at least) under each link that has mesh visuals
    drawn = [m.name for m in app.scene.urdf._meshes]
    links = mesh_links(arm.urdf) - {app.scene.visual.base_link}  # the root's meshes hang from the root node
    assert len(links) >= 5
    for link in links:
        assert any(f"/{link}/" in n for n in drawn), link
    assert app.scene.arm_warnings == []
    assert bool(arm.neutral) == fingers  # the Panda's finger joint, held off the chain
    app.session.step(300)
    app.push()
    snap = app.session.snapshot()
    np.testing.assert_allclose(drawn_end_effector(app), arm.forward(snap.pose), atol=1e-9)
    return arm


def test_the_ur5_is_drawn_and_posed():
    app = App(port=0, robot="ur5", environment_map=False, shadows=False)
    try:
        _drawn_and_posed(app, fingers=False)
        assert app.panel.error == "", app.panel.error
    finally:
        app.close()


def mesh_links(urdf) -> set[str]:
    return {link.name for link in urdf.robot.links if any(v.geometry is not None and v.geometry.mesh is not None
                                                          for v in link.visuals)}


def drawn_end_effector(app) -> np.ndarray:
    """Where the scene's visual model puts the end-effector link now (root frame)."""
    arm = app.scene.arm
    return app.scene.visual.get_transform(arm.ee_link, arm.root_link)[:3, 3]


# The Panda (meshes, a finger joint held off the chain, a segment that stretches) and the xArm7 (the end
# effector on its flange: a tool is mounted) between them take every path of the drawing in the page;
# the UR5 is drawn and posed without a browser below (and in the page too when the screenshots are retaken).
PAGE_ROBOTS = [("panda", True), ("xarm7", False)] + [("ur5", False)] * bool(os.environ.get("VMC_ROBOT_SCREENSHOTS"))


@pytest.mark.parametrize("name, fingers", PAGE_ROBOTS)
def test_a_gallery_robot_is_drawn_posed_learns_and_extends(browser, name, fingers):  # noqa: F811
    app = App(port=0, robot=name, environment_map=False, shadows=False)
    try:
        arm = _drawn_and_posed(app, fingers)

        page = open_app(browser, app, 1400, 850)
        press(page, "Run")
        assert wait_until(lambda: shown_step(page) > 400, timeout=60)
        press(page, "Pause")
        assert wait_until(lambda: not app.session.running)
        paused = shown_step(page)
        press(page, "Run")  # Run works again after Pause
        assert wait_until(lambda: shown_step(page) > paused + 50, timeout=60)
        press(page, "Pause")
        assert wait_until(lambda: not app.session.running)

        press(page, "Extend last segment")
        assert wait_until(lambda: app.session.learner.extended, timeout=20)
        assert wait_until(lambda: app.scene.urdf_model is app.session.learner.world.arm.urdf, timeout=30)
        longer = app.session.learner.world.arm
        if arm.last_segment_length == 0:  # xArm7: the end effector on the flange; a tool is mounted
            tool = arm.ee_link + TOOL_LINK_SUFFIX
            assert tool in app.scene.visual.link_map
            assert any(f"/{tool}/" in m.name for m in app.scene.urdf._meshes)  # its cylinder is drawn
        assert longer.last_segment_length == pytest.approx(arm.last_segment_length + longer.extension)

        # reach for the middle of the work space; the drawn end effector is where the model says
        ws = app.session.learner.config.workspace
        app.panel.reach.reach_to(tuple((np.asarray(ws.low) + ws.high) / 2))
        app.push()
        reach = app.session.snapshot().reach
        assert reach is not None
        # the ee link's frame: moved out with a stretched segment; on a flange it stays, and the tool goes on
        np.testing.assert_allclose(drawn_end_effector(app), (longer if arm.last_segment_length > 0 else arm).forward(
            reach.thetas[-1]), atol=1e-9)
        app.push()
        assert app.panel.error == "", app.panel.error  # nothing went wrong drawing any of it
        if os.environ.get("VMC_ROBOT_SCREENSHOTS"):
            page.add_style_tag(content=".mantine-Notifications-root { display: none !important; }")
            time.sleep(2.0)  # the software renderer needs a few frames
            DOCS.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(DOCS / f"{name}.png"))
            if name == "panda":  # and on a large screen
                page.set_viewport_size({"width": 1920, "height": 1080})
                time.sleep(2.0)
                page.screenshot(path=str(DOCS / "panda-1920.png"))
        page.close()
    finally:
        app.close()
