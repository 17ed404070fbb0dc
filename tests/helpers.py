"""Small helpers shared by the tests that drive the live app."""

import time


def wait_until(condition, timeout: float = 10.0, poll: float = 0.05) -> bool:
    """Poll `condition()` until it is true or `timeout` seconds have passed; its last value."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(poll)
    return condition()


def click(button) -> None:
    """Press a viser GUI button from the server side, as a browser's click does."""
    button.value = True


def reset_app(app, t_max: float = 10_000) -> None:
    """Leave a live app as a test found it: paused, not reaching, no message, a fresh network."""
    app.session.pause()
    app.panel.reach.stop_reaching()
    app.panel.error = ""
    app.panel.schedules.t_max.value = t_max
    app.session.reset()
    app.push()
