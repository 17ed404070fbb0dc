"""Presenter and audience (app/audience.py), end to end: with a control token only the tabs that
entered it act; every other tab watches, and the server refuses what it sends to a control — also
as raw websocket messages. Without a token (127.0.0.1) every tab acts, as the other tests show."""

from __future__ import annotations

import time

import pytest

from app import App
from helpers import wait_until
from test_bad_input_app import Client
from test_browser import browser  # noqa: F401 (the module's Chromium)
from test_browser_show import open_page

pytestmark = pytest.mark.browser

TOKEN = "presenter-token-42"


@pytest.fixture(scope="module")
def app():
    app = App(port=0, environment_map=False, shadows=False, token=TOKEN)
    yield app
    app.close()


def test_a_watching_tab_changes_nothing_and_a_tab_with_the_token_controls(app, browser):
    panel, session = app.panel, app.session
    watcher = open_page(browser, app)
    try:
        assert wait_until(lambda: "This tab watches" in watcher.inner_text("body"), 20)
        for name in ("Run", "Step", "Reset", "Reproduce the book"):
            assert watcher.get_by_role("button", name=name).is_disabled()
        t = session.learner.t
        watcher.get_by_role("button", name="Step").dispatch_event("click")  # a disabled button: nothing
        time.sleep(1.0)
        assert session.learner.t == t and not session.running

        presenter = open_page(browser, app)
        try:
            box = presenter.locator("div").filter(has=presenter.locator("label", has_text="Control token")) \
                .filter(has=presenter.locator("input")).last.locator("input").first
            box.fill(TOKEN)
            assert wait_until(lambda: "This tab watches" not in presenter.inner_text("body"), 20)
            run = presenter.get_by_role("button", name="Run")
            assert wait_until(run.is_enabled, 20)
            run.click()
            assert wait_until(lambda: session.running, 30)
            # the watcher sees the run go on, and still controls nothing
            assert wait_until(lambda: "steps/s" in watcher.inner_text("body"), 60)
            assert watcher.get_by_role("button", name="Pause").is_disabled()
            assert wait_until(presenter.get_by_role("button", name="Pause").is_enabled, 20)
            presenter.get_by_role("button", name="Pause").click()
            assert wait_until(lambda: not session.running, 30)
        finally:
            presenter.close()
    finally:
        watcher.close()


def test_raw_websocket_messages_of_a_watcher_are_refused(app):
    panel, session = app.panel, app.session
    client = Client(app.port)
    try:
        before = app.guard.refused
        t, seed = session.learner.t, session.seed
        client.send("GuiUpdateMessage", uuid=panel.learn.step_button._impl.uuid, updates={"value": True})
        client.send("GuiUpdateMessage", uuid=panel.learn.run_button._impl.uuid, updates={"value": True})
        client.send("GuiUpdateMessage", uuid=panel.learn.seed._impl.uuid, updates={"value": 7})
        client.send("GuiUpdateMessage", uuid=panel.schedules.t_max._impl.uuid, updates={"value": 50.0})
        client.send("TransformControlsDragStartMessage", name="/drag")
        client.send("TransformControlsUpdateMessage", name="/drag", wxyz=[1.0, 0.0, 0.0, 0.0],
                    position=[0.3, 0.1, 0.1])
        client.send("ShareUrlRequest")  # nobody may open a public share tunnel
        assert wait_until(lambda: app.guard.refused >= before + 7, 20)
        time.sleep(0.5)
        snap = session.snapshot()
        assert session.learner.t == t and not snap.running and snap.seed == seed
        assert snap.schedules.end_step == 10_000 and snap.reach_target is None
        assert panel.error == ""  # said to that tab alone, not in everyone's message line
    finally:
        client.close()
    # the same messages from a tab that came with the token in its link are applied
    presenter = Client(app.port, f"/control/{TOKEN}")
    try:
        assert wait_until(lambda: len(panel.audience.presenters) >= 1, 20)
        presenter.send("GuiUpdateMessage", uuid=panel.learn.step_button._impl.uuid, updates={"value": True})
        assert wait_until(lambda: session.learner.t == t + 1, 20)
    finally:
        presenter.close()


def test_a_wrong_token_unlocks_nothing(app):
    audience = app.panel.audience
    client = Client(app.port, "/control/not-the-token")
    try:
        assert wait_until(lambda: len(app.server.get_clients()) >= 1, 10)
        newest = max(app.server.get_clients())
        time.sleep(1.0)
        assert newest not in audience.presenters and not audience.may_act(newest)
    finally:
        client.close()
