"""The control panel: a fixed top (progress and one message line) over tabs — Learn, Reach,
Cameras, Schedules, Maps, Beyond.

The top always shows where the run is (step of t_max, a progress bar, steps/s, time left, the
latest errors and when they were measured) and one message line, which each new message (a
refused input, what a command did, the reach feedback) replaces. The Learn tab holds what a
first visit needs — Run, Pause, Step, the speed, the book's experiment, the arm change, the error
plot — and fits a 1400×850 window without scrolling. Every control has a hint in plain words,
with the book's symbol beside its label.

Each part of the page is a builder of its own in app/tabs/: `top.py` (the fixed top), `learn.py`,
`reach.py`, `cameras.py`, `schedules.py`, `maps.py` and `beyond.py`, reached as `panel.top`,
`panel.learn`, `panel.reach`, ... (a tab's handles: `panel.learn.run_button`). `Panel` is their
composition and owns what they share:

- registration: every control goes through `Panel.control`, and every callback through
  `Panel.on_click` / `Panel.on_update`, which refuse to act for a tab that may not
  (`app/audience.py`: a view-only page, or a watching tab when a control token is set); whether a
  control can act now goes through `Panel.enable`, which shows it in every tab that may act.
  A few controls only change the tab that uses them (fit its view, download the curve): they
  are `Panel.viewer_control`s, which every tab may use;
- commands: callbacks are small closures that call one `Session` command each through
  `Panel.do` (the session takes its lock); errors from bad input go to the message line as one
  sentence (`Panel.error`), and the inputs of that group show the session's value again;
- the message line shows the newest news: what the session said last (every message is news, a
  repeated one too), the reach feedback when the target moved, a refused input, or what the
  panel said itself, whichever came last by the time each came (`_message_line`), so it never
  contradicts a tab;
- the inputs that show session state (`SYNCED` groups): `_sync_inputs` writes only the groups that
  changed or were refused, so a value a page has just sent is never overwritten by an old one;
- `update(snapshot, drawings)`, called by the push loop, which only writes to display elements.

Map names from the browser are plain file names, checked against the maps folder (app/tabs/maps.py).
"""

from __future__ import annotations

import contextlib
import os
import threading
import time

import viser

from vmc import ConfigError
from vmc.core.checks import first_line

from .audience import Audience
from .recording import Recorder
from .guard import LatestWins, bounded
from .session import Session
from .tabs.beyond import BeyondTab
from .tabs.cameras import CamerasTab
from .tabs.learn import LearnTab, slider_from_speed
from .tabs.maps import MapsTab
from .tabs.reach import ReachTab, reach_text
from .tabs.schedules import SchedulesTab
from .tabs.top import FixedTop

SYNCED = ("schedules", "robot", "seed", "speed", "options")  # the groups of inputs that show session state
PANEL_WIDTH = 430  # px of the docked panel at first (each tab then gets a width for its window, app/server.py)


class Panel:
    """The fixed top and the tabs, and what they share: registration, commands, the message line,
    and the inputs that show the session's values."""

    def __init__(self, server: viser.ViserServer, session: Session, frames, *, maps_dir: str | os.PathLike = "maps",
                 view_only: bool = False, shadows: bool = True, token: str | None = None, recorder=None,
                 fit_view=None):
        """`shadows`: whether the 3-D scene starts with shadows (the "Shadows" checkbox turns them on
        and off for every page); `token`: only the tabs that enter it control (app/audience.py);
        `recorder`: the app's app.recording.Recorder (the Record button); `fit_view(client)`: frame
        that tab's view on the scene (the "Fit the view" button)."""
        self.server, self.session, self.frames = server, session, frames
        self.recorder = recorder if recorder is not None else Recorder(server)
        self.fit_view = fit_view or (lambda client: None)
        self.view_only = bool(view_only)
        self.audience = Audience(server, token=token, view_only=view_only)
        self.controls: list = []  # every handle that changes state (disabled for tabs that watch)
        self.refused = 0  # callbacks refused because their tab may not act
        self._error, self._error_at = "", -1.0  # news for the message line, each with its time
        self._said_here, self._said_here_at = "", -1.0  # what the panel itself said (a recording's end)
        snap = session.snapshot()
        self._synced_schedules = snap.schedules
        self._synced = (snap.robots, snap.robot, snap.seed, snap.options, snap.speed)
        self._stale: set[str] = set()  # groups of inputs to show the session's values again (SYNCED)
        self._stale_lock = threading.Lock()  # refusals come from viser's thread pool
        self.syncing = False  # inputs are being set to show values: their callbacks must not send them
        gui = server.gui
        gui.main_panel.dock_right()  # beside the scene, not over it; collapsible with its own control
        gui.main_panel.set_width(PANEL_WIDTH)
        self.top = FixedTop(gui)
        self.audience.entry_order = self.top.message.order + 0.5  # a watching tab's token field: below it
        tabs = gui.add_tab_group()
        with tabs.add_tab("Learn"):
            self.learn = LearnTab(self, gui)
        with tabs.add_tab("Reach"):
            self.reach = ReachTab(self, gui)
        with tabs.add_tab("Cameras"):
            self.cameras = CamerasTab(self, gui, shadows)
        with tabs.add_tab("Schedules"):
            self.schedules = SchedulesTab(self, gui)
        with tabs.add_tab("Maps"):
            self.maps = MapsTab(self, gui, maps_dir)
        with tabs.add_tab("Beyond"):
            self.beyond = BeyondTab(self, gui)
        # A reload starts without a stale mode; a tab that only watches changes nothing by coming.
        server.on_client_connect(lambda _: None if self.audience.restricted else self.reach.stop_reaching())

    # --- registration -------------------------------------------------------------------------

    def control(self, handle):
        """Register a control; on a view-only page an input a client changes anyway is set back."""
        self.controls.append(self.audience.register(handle))
        if self.view_only and not isinstance(handle, viser.GuiButtonHandle):
            initial = handle.value

            def put_back(_, handle=handle, initial=initial) -> None:
                if not self.syncing and handle.value != initial:
                    handle.value = initial
            handle.on_update(put_back)
        return handle

    @staticmethod
    def viewer_control(handle):
        """A control that changes only the tab that uses it (its view, a download): every tab may."""
        return handle

    def enable(self, handle, on: bool) -> None:
        """Whether `handle` can act now, shown in every tab that may act (disabled for the others)."""
        self.audience.enable(handle, on)

    def allowed(self, client_id=None) -> bool:
        """Whether the tab `client_id` may act (None: this process): False, and the refusal counted,
        on a view-only page or for a watching tab."""
        if self.audience.may_act(client_id):
            return True
        self.refused += 1
        return False

    def _guard(self, callback):
        """`callback`, refusing to act for a tab that may not (the server side of the disabled controls)."""
        def guarded(event):
            client_id = getattr(event, "client_id", None)
            if self.allowed(client_id):
                return callback(event)
            if client_id is not None:
                self.audience.refuse(client_id)
            return None
        return LatestWins(guarded)  # repeated commands never pile up: the latest waits, the rest are dropped

    def on_click(self, handle, callback) -> None:
        handle.on_click(self._guard(callback))

    def on_update(self, handle, callback) -> None:
        handle.on_update(self._guard(callback))

    # --- commands -----------------------------------------------------------------------------

    @property
    def error(self) -> str:
        """The last refused input, shown in the message line (until newer news); "" for none."""
        return self._error

    @error.setter
    def error(self, text: str) -> None:
        self._error = text
        self._error_at = time.monotonic() if text else -1.0

    @property
    def newest_news(self) -> float:
        """When the panel's own newest news came (a refusal, something it said): a new one is
        something to show."""
        return max(self._error_at, self._said_here_at)

    def say(self, text: str) -> None:
        """A message of the panel's own (not a session command's) for the message line."""
        self._said_here, self._said_here_at = text, time.monotonic()

    def do(self, command, *args, _inputs: str | None = None, **kwargs):
        """Run a session command; a refused input becomes a one-line message in the status line,
        and the inputs of group `_inputs` (all when None) show the session's values again."""
        try:
            result = command(*args, **kwargs)
        except (ConfigError, ValueError) as exc:
            self.error = first_line(exc)
            self.show_again(_inputs)
            return None
        self.error = ""
        return result

    def show_again(self, inputs: str | None = None) -> None:
        """After a refused value: the inputs of that group (one of SYNCED, or all) show the
        session's values again (next update); the others keep what they show, which may be a
        value just sent whose callback has not run yet."""
        with self._stale_lock:
            self._stale.update(SYNCED if inputs is None else (inputs,))

    @contextlib.contextmanager
    def showing_values(self):
        """Set inputs to show values without their callbacks sending them to the session."""
        self.syncing = True
        try:
            yield
        finally:
            self.syncing = False

    # --- display ------------------------------------------------------------------------------

    def update(self, snap, drawings) -> None:
        self.top.show(snap, self._message_line(snap))
        self.schedules.show(snap)
        self.learn.show(snap)
        self.cameras.show(snap)
        self.reach.show(snap)
        self.beyond.show(snap)
        self._sync_inputs(snap)
        self.maps.show(snap)
        self.cameras.show_pictures(snap, drawings)

    def _message_line(self, snap) -> str:
        """The newest of: what the session said last, the reach feedback (when the target moved), a
        refused input, what the panel said itself; each comes with its time, the latest wins."""
        reaching = snap.reach_target is not None
        newest = max(self._error_at, snap.message_at, snap.reach_at if reaching else -1.0, self._said_here_at)
        if newest == self._error_at and self._error:
            return f"⚠ {bounded(self._error)}"
        if newest == self._said_here_at and self._said_here:
            return bounded(self._said_here)
        if reaching and newest == snap.reach_at:
            return bounded("Reaching: " + reach_text(snap.reach).replace("**", ""))
        return bounded(snap.message) or " "

    def _sync_inputs(self, snap) -> None:
        """Show values set elsewhere (a book run, a loaded map, another tab, a refused input)
        without re-sending them to the session. Only the inputs whose value changed are written:
        a value just sent by this page, whose callback has not run yet, is not overwritten by an
        old one because something else changed (a seed's new network, say)."""
        synced = (snap.robots, snap.robot, snap.seed, snap.options, snap.speed)
        if snap.schedules == self._synced_schedules and synced == self._synced and not self._stale:
            return
        robots, robot, seed, options, speed = self._synced
        with self._stale_lock:
            stale, self._stale = self._stale, set()
        learn = self.learn
        with self.showing_values():
            if snap.schedules != self._synced_schedules or "schedules" in stale:
                self.schedules.show_values(snap.schedules)
            if tuple(learn.robot.options) != snap.robots:
                learn.robot.options = snap.robots
            if (snap.robots, snap.robot) != (robots, robot) or "robot" in stale:
                learn.robot.value = snap.robot
            if snap.seed != seed or "seed" in stale:
                learn.seed.value = snap.seed
            if snap.speed != speed or "speed" in stale:
                learn.speed.value = slider_from_speed(snap.speed)
            if snap.options != options or "options" in stale:
                self.beyond.show_options(snap.options)
        self._synced_schedules = snap.schedules
        self._synced = synced
