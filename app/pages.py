"""Each browser tab as it comes: a loading notice, a panel as wide as its window wants, a view
framed on the whole scene for its window's shape, and then its controls (app/audience.py).

viser tells the server a tab's canvas size in the tab's camera reports: the first comes once its
3-D view is up (seconds in a browser without a GPU), while the canvas still fills the whole window;
the panel docks beside it a moment later (or seconds later on a busy machine), and a new report
says so. `Pages` follows each tab's reports:

- the panel gets a width for the window (`panel_width`): 430 px in a window 850 px high (1400 ×
  850), about 540 at 1080 (1920 × 1080), 400 at 700 and below (the tabs' names need it), never
  more than two fifths of the window, so
  the scene keeps most of it. It goes by the window's height, which the reports tell exactly: the
  canvas is as high as the window, while its width is the window's before the panel docks and the
  window's less the panel's after, and which of the two a report says cannot be told;
- until the user moves the view, it is framed on the whole scene (`fit`) whenever the canvas
  changes its shape — the first report, the dock, a new panel width, a resized window — so that
  nothing is ever cut off at first sight;
- after the first framed view comes back (a page still busy loading answers only when it is
  done), the audience is told the page is up and the loading notice goes.

`fit(client)` is also the "Fit the view" button (the view follows the canvas again), and
`fit_all()` re-frames every tab when the robot or its scene changes.
"""

from __future__ import annotations

import dataclasses
import threading
import time

import numpy as np

from .framing import framing

START_WIDTH = 430  # px: the panel's width in every tab before its own (Panel sets it)
FOV = float(np.radians(50.0))  # the framed view's vertical angle


def panel_width(height: float, canvas: float) -> int:
    """The panel's width (px) for a window `height` px high whose canvas is `canvas` px wide (with or
    without the panel docked beside it): 430 at 850 high, growing with the height, at most two
    fifths of the window and within 400..560 (the six tabs' names need 400)."""
    wanted = START_WIDTH + 0.47 * (height - 850)
    return int(round(max(400.0, min(560.0, wanted, 0.4 * (canvas + START_WIDTH)))))


@dataclasses.dataclass
class Tab:
    """What is known of one browser tab's window and view."""

    notice: object
    height: int | None = None  # the canvas's (the window's) height the panel's width was chosen for
    width: int = START_WIDTH  # the panel's width sent to it
    aspect: float | None = None  # the canvas shape the view was last framed for
    framed: tuple | None = None  # (position, look_at) set last, while the view follows the canvas
    framed_at: float = 0.0
    ready: bool = False


class Pages:
    """The tabs whose page is up, and how each is greeted, sized and framed."""

    def __init__(self, server, scene, audience, stopped: threading.Event, timeout: float = 60.0):
        self.server, self.scene, self.audience = server, scene, audience
        self._stopped, self.timeout = stopped, timeout
        self.ready: set[int] = set()  # tabs whose loading notice has gone
        self.tabs: dict[int, Tab] = {}
        self._lock = threading.Lock()
        server.on_client_connect(self.greet)
        server.on_client_disconnect(self._gone)

    @property
    def widths(self) -> dict[int, int]:
        """The panel width each tab has."""
        return {client_id: tab.width for client_id, tab in self.tabs.items()}

    def frame(self, camera, aspect: float) -> tuple:
        """Point a camera (the initial one, or a tab's) at the whole scene for a window of `aspect`,
        with a view angle of FOV (viser's 75° puts the eye so close that the arm in front fills half
        the view)."""
        camera.fov = FOV
        eye, centre = framing(self.scene.framed_points(), aspect=aspect, fov=FOV, direction=self.scene.view_direction)
        camera.up = (0.0, 0.0, 1.0)
        camera.position, camera.look_at = tuple(eye), tuple(centre)
        return eye, centre

    def fit(self, client) -> None:
        """Frame the tab's own view on the whole scene (the "Fit the view" button); it follows the
        canvas's shape again until the user moves it."""
        tab = self.tabs.get(getattr(client, "client_id", None))
        if tab is None:
            return
        try:
            self._frame_tab(client, tab, client.camera.aspect)
        except AssertionError:  # viser: no camera report from that tab yet
            pass

    def fit_all(self) -> None:
        """Frame every tab's view again (another robot, another scene)."""
        for client_id, client in self.server.get_clients().items():
            if client_id in self.ready:
                self.fit(client)

    def _frame_tab(self, client, tab: Tab, aspect: float) -> None:
        eye, centre = self.frame(client.camera, aspect)
        tab.aspect, tab.framed, tab.framed_at = aspect, (eye, centre), time.time()

    def greet(self, client) -> None:
        """A new page: a loading notice until it answers; then its reports size and frame it."""
        notice = client.add_notification("Loading the 3-D scene…", "The page may not answer clicks until this "
                                         "note goes.", loading=True, with_close_button=False)
        with self._lock:
            self.tabs[client.client_id] = Tab(notice)
        client.camera.on_update(lambda camera, client=client: self._report(client))
        threading.Thread(target=self._give_up_later, args=(client,), daemon=True).start()

    def _report(self, client) -> None:
        """A camera report from the tab: learn its window, size its panel, frame its view."""
        with self._lock:
            tab = self.tabs.get(client.client_id)
            if tab is None:
                return
            camera = client.camera
            width, height = int(camera.image_width), int(camera.image_height)
            if width <= 0 or height <= 0:
                return
            if tab.height != height:  # the first report, or a resized window
                tab.height = height
                wanted = panel_width(height, width)
                if abs(wanted - tab.width) > 8:
                    tab.width = wanted
                    client.gui.main_panel.set_width(wanted)
            self._follow(client, tab, camera, width / height)

    def _follow(self, client, tab: Tab, camera, aspect: float) -> None:
        """Frame the view for the canvas's shape while it follows it; once the user moves the view
        (a report after the framed one, elsewhere), it is theirs until "Fit the view"."""
        if tab.framed is not None and camera.update_timestamp > tab.framed_at + 0.2:
            eye, centre = tab.framed
            moved = not (np.allclose(camera.position, eye, atol=1e-4 * (1 + np.abs(eye).max()))
                         and np.allclose(camera.look_at, centre, atol=1e-4 * (1 + np.abs(centre).max())))
            if moved:
                tab.framed = None
        if tab.framed is None and tab.aspect is not None:
            return  # the user's own view
        if tab.aspect is None or abs(aspect - tab.aspect) > 1e-3:
            self._frame_tab(client, tab, aspect)
        elif not tab.ready and camera.update_timestamp > tab.framed_at:
            self._up(client, tab)  # the framed view came back: the page is up

    def _up(self, client, tab: Tab) -> None:
        tab.ready = True
        self.ready.add(client.client_id)
        try:
            tab.notice.remove()
        except Exception:
            pass
        threading.Thread(target=self.audience.ready, args=(client,), daemon=True).start()

    def _give_up_later(self, client) -> None:
        """A page that never reports within the timeout loses its notice all the same."""
        end = time.monotonic() + self.timeout
        while time.monotonic() < end and not self._stopped.is_set():
            tab = self.tabs.get(client.client_id)
            if tab is None or tab.ready:
                return
            time.sleep(0.2)
        with self._lock:
            tab = self.tabs.get(client.client_id)
            if tab is not None and not tab.ready:
                self._up(client, tab)

    def _gone(self, client) -> None:
        with self._lock:
            self.tabs.pop(client.client_id, None)
            self.ready.discard(client.client_id)
