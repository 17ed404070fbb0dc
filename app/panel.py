"""The control panel: a fixed top (progress and one message line) over tabs — Learn, Reach,
Cameras, Schedules, Maps, Beyond.

The top always shows where the run is (step of t_max, a progress bar, steps/s, time left, the
latest errors and when they were measured) and one message line, which each new message (a
refused input, what a command did, the reach feedback) replaces. The Learn tab holds what a
first visit needs — Run, Pause, Step, the speed, the book's experiment, the arm change, the error
plot — and fits a 1400×850 window without scrolling. Every control has a hint in plain words,
with the book's symbol beside its label.

Callbacks are small closures that call one `Session` command each (the session takes its lock);
errors from bad input go to the message line as one sentence, and the input shows the session's
value again. Every control is registered through `Panel._on`, which refuses to act on a view-only
page (the controls are also disabled there, but a disabled handle still fires its callbacks when
a client or Python sets it). `Panel.update(snapshot)` is called by the push loop and only writes
to display elements.

Map names from the browser are plain file names, checked by `vmc.io.maps.safe_map_path`
against the maps folder: nothing a browser sends reads or writes anywhere else.
"""

from __future__ import annotations

import math
import os
import threading
import time
from pathlib import Path

import numpy as np
import viser

from vmc import ConfigError
from vmc.core.checks import first_line as _first_line
from vmc.world.workspace import BOOK_LENGTH
from vmc.io.maps import MapFileError, list_maps, safe_map_path

from . import error_plot
from .guard import LatestWins, bounded
from .picture import picture_size, render
from .session import SCHEDULE_FIELDS, Session
from .state import Reach

SYNCED = ("schedules", "robot", "seed", "speed", "options")  # the groups of inputs that show session state
SPEED_MAX = 4.0  # the speed slider is log10(steps/s); its top end means "as fast as it goes"
SCHEDULE_LABELS = {"eps": "ε", "eps_out": "ε′", "sigma": "σ", "sigma_out": "σ′"}
SCHEDULE_WORDS = {"eps": "Input step size ε", "eps_out": "Output step size ε′",
                  "sigma": "Input neighbourhood σ", "sigma_out": "Output neighbourhood σ′"}
SCHEDULE_HINTS = {
    "eps": "How far the winner and its neighbours move toward the cameras' image of the target (the lattice's learning rate).",
    "eps_out": "How far the joint angles θ and Jacobians A of the winner and its neighbours move toward their corrections.",
    "sigma": "How many lattice neighbours move with the winner in camera space (in lattice steps).",
    "sigma_out": "How many lattice neighbours share the winner's θ and A corrections (in lattice steps); 0 = no cooperation.",
}
SCHEDULE_RANGES = {"eps": (0.0, 1.0, 0.005), "eps_out": (0.0, 1.0, 0.005),
                   "sigma": (0.0, 6.0, 0.01), "sigma_out": (0.0, 6.0, 0.01)}
PICTURE_PERIOD = 0.5  # s between panel picture updates (the 3-D views update at the push rate; the
# pictures cost ~12 ms each time, so 2 Hz keeps the app under a fifth of a core)
DRAG_START = (0.3, 0.0, 0.12)
NO_MAPS = "(no maps yet)"
MAPS_PERIOD = 2.0  # s between re-reading the maps folder
SENSOR_CHOICES = {"ideal": "ideal (no pixels)", "center": "pixel centres", "centroid": "sub-pixel centroid",
                  "exact": "noise only (no pixel grid)"}
MAP_CHOICES = {"lattice": "Kohonen lattice (book)", "gas": "neural gas"}
NUDGE_START = ((0.02, 0.0, 0.0), (2.0, 0.0))  # (dx, dy, dz), (yaw°, pitch°)
PANEL_WIDTH = 430  # px of the docked panel (the user can resize and collapse it)
PLOT_HEIGHT = 230  # px: with the top and the Learn tab's buttons, the whole plot fits 850 px
REACH_MARGIN = 0.1  # the gizmo stays within the work space grown by this fraction of its size


def speed_from_slider(value: float) -> float | None:
    """Steps per second for a slider value; None (as fast as it goes) at the top."""
    return None if value >= SPEED_MAX else float(10.0 ** value)


class TopLines:
    """The fixed top's text as one string (`.content`): the progress line, then the message line."""

    def __init__(self, progress, message):
        self.progress, self.message = progress, message

    @property
    def content(self) -> str:
        return self.progress.content + "\n\n" + self.message.content


class Panel:
    """All GUI elements and their callbacks."""

    def __init__(self, server: viser.ViserServer, session: Session, frames, *, maps_dir: str | os.PathLike = "maps",
                 view_only: bool = False, shadows: bool = True):
        """`shadows`: whether the 3-D scene starts with shadows (the "Shadows" checkbox turns them on
        and off for every page)."""
        self.server, self.session, self.frames = server, session, frames
        self.maps_dir = Path(maps_dir)
        self.view_only = bool(view_only)
        self.controls: list = []  # every handle that changes state (disabled on a view-only page)
        self.refused = 0  # callbacks refused because the page is view-only
        self.error = ""  # the last refused input, shown in the message line
        snap = session.snapshot()
        self._synced_schedules = snap.schedules
        self._synced = (snap.robots, snap.robot, snap.seed, snap.options, snap.speed)
        self._stale: set[str] = set()  # groups of inputs to show the session's values again (SYNCED)
        self._stale_lock = threading.Lock()  # refusals come from viser's thread pool
        self._syncing = False
        self._quiet = False
        self._picture_time = 0.0
        self._picture_key = None
        self._maps_time = 0.0
        self._said = (snap.message, None)  # the session's message and the reach target last seen
        self._latest = snap.message  # what the message line says (the newest of the two)
        self._plot_series = None
        gui = server.gui
        gui.main_panel.dock_right()  # beside the scene, not over it; collapsible with its own control
        gui.main_panel.set_width(PANEL_WIDTH)
        self.progress = gui.add_markdown("starting…")
        self.progress_bar = gui.add_progress_bar(0.0, color="blue")
        self.message = gui.add_markdown(" ")
        self.status = TopLines(self.progress, self.message)
        tabs = gui.add_tab_group()
        with tabs.add_tab("Learn"):
            self._learning_controls(gui)
        with tabs.add_tab("Reach"):
            self._reach_controls(gui)
        with tabs.add_tab("Cameras"):
            self._view_controls(gui, frames, shadows)
            self._camera_controls(gui)
        with tabs.add_tab("Schedules"):
            self._schedule_controls(gui)
        with tabs.add_tab("Maps"):
            self._map_controls(gui)
        with tabs.add_tab("Beyond"):
            self._option_controls(gui)
        if self.view_only:
            for handle in self.controls:
                handle.disabled = True
        server.on_client_connect(lambda _: self.stop_reaching())  # a reload starts without a stale mode

    # --- building -----------------------------------------------------------------------------

    def _control(self, handle):
        """Register a control; on a view-only page an input a client changes anyway is set back."""
        self.controls.append(handle)
        if self.view_only and not isinstance(handle, viser.GuiButtonHandle):
            initial = handle.value

            def put_back(_, handle=handle, initial=initial) -> None:
                if not self._syncing and handle.value != initial:
                    handle.value = initial
            handle.on_update(put_back)
        return handle

    def _guard(self, callback):
        """`callback`, refusing to act on a view-only page (the server side of the disabled controls)."""
        def guarded(event):
            if self.view_only:
                self.refused += 1
                return None
            return callback(event)
        return LatestWins(guarded)  # repeated commands never pile up: the latest waits, the rest are dropped

    def _set_shadows(self, on: bool) -> None:
        self.server.scene.configure_default_lights(True, cast_shadow=bool(on))

    def _on_click(self, handle, callback) -> None:
        handle.on_click(self._guard(callback))

    def _on_update(self, handle, callback) -> None:
        handle.on_update(self._guard(callback))

    def _learning_controls(self, gui) -> None:
        s = self.session
        c = self._control
        self.run_button = c(gui.add_button(
            "Run", icon=viser.Icon.PLAYER_PLAY,
            hint="Train until t_max (the end of the schedules), then pause. At or past t_max, Run keeps "
                 "going until Pause (the schedules hold their final values)."))
        self.pause_button = c(gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE,
                                             hint="Stop training; Run goes on from here."))
        self.step_button = c(gui.add_button(
            "Step", icon=viser.Icon.PLAYER_TRACK_NEXT,
            hint="One learning step: a random target, a gross move, one correction, and the update of the map."))
        self.speed = c(gui.add_slider(
            "Speed (steps/s)", min=0.0, max=SPEED_MAX, step=0.25, initial_value=SPEED_MAX,
            marks=((0, "1"), (1, "10"), (2, "100"), (3, "1k"), (4, "max")),
            hint="Learning steps per second, on a log scale: 1, 10, 100, 1000, or as fast as the "
                 "learner goes (the right end). The number in the box is log10 of it; 4 means max."))
        self.plot = gui.add_uplot(data=(np.zeros(2), np.ones(2)), series=({"label": "step"}, {"label": "-"}),
                                  axes=error_plot.AXES, legend=error_plot.LEGEND, padding=error_plot.PADDING,
                                  height=PLOT_HEIGHT)
        self._show_plot(s.snapshot())
        self.book_button = c(gui.add_button(
            "Reproduce the book", icon=viser.Icon.BOOK,
            hint="Fig. 11.7 live: a fresh network with the book's schedules, trained to 10 000 steps, "
                 "the last arm segment lengthened at step 7000 (watch the error jump and recover)."))
        self.extend_button = c(gui.add_button(
            "Extend last segment", icon=viser.Icon.ARROWS_MAXIMIZE,
            hint="Lengthen the arm's last segment (by 0.05 for the book's arm); the learner is not told and "
                 "must re-learn from what the cameras see."))
        self.restore_button = c(gui.add_button(
            "Restore segment", icon=viser.Icon.ARROWS_MINIMIZE,
            hint="Give the last segment its original length back (only after Extend)."))
        self.robot = c(gui.add_dropdown("Robot", s.robots, initial_value=s.robot,
                                        hint="Which arm learns: a new network for it (t = 0)."))
        self.seed = c(gui.add_number("Seed", initial_value=s.seed, min=0, step=1,
                                     hint="The random seed of a new network: the same seed gives the same run."))
        self.reset_button = c(gui.add_button("Reset", icon=viser.Icon.REFRESH,
                                             hint="A new network for this robot and seed, at t = 0."))
        self._on_click(self.step_button, lambda _: self._do(s.step, 1))
        self._on_click(self.run_button, lambda _: self.run())
        self._on_click(self.pause_button, lambda _: self._do(s.pause))
        self._on_update(self.speed, lambda e: self._set_speed(e.target.value))
        self._on_update(self.robot, lambda e: None if self._syncing else self._renew(s.reset, robot=e.target.value,
                                                                                     _inputs="robot"))
        self._on_update(self.seed, lambda e: None if self._syncing else self._renew(s.reset, seed=e.target.value,
                                                                                    _inputs="seed"))
        self._on_click(self.reset_button,
                       lambda _: self._renew(s.reset, robot=self.robot.value, seed=self.seed.value))
        self._on_click(self.book_button, lambda _: self._renew(s.reproduce_book))
        self._on_click(self.extend_button, lambda _: self._do(s.extend))
        self._on_click(self.restore_button, lambda _: self._do(s.restore))

    def _view_controls(self, gui, frames, shadows: bool) -> None:
        c = self._control
        self.show_crosses = c(gui.add_checkbox(
            "θ_r crosses + error lines", False,
            hint="Fig. 11.5: a cross where each camera sees the end effector at a node's joint angles θ_r, "
                 "and a line from it to the node: short lines mean θ_r reaches the node's spot."))
        self.show_tripods = c(gui.add_checkbox(
            "Jacobian tripods", False,
            hint="Fig. 11.6: small test moves along the box's x (red), y (green) and z (blue) edges made with "
                 "each node's Jacobian A_r; right-angled tripods mean A_r is learned."))
        self.shadows = c(gui.add_checkbox(
            "Shadows", bool(shadows), hint="Shadows in the 3-D scene. Without a GPU (software WebGL) "
            "a browser draws nearly twice as many frames per second without them."))
        self._set_shadows(bool(shadows))
        self._on_update(self.shadows, lambda e: self._set_shadows(e.target.value))
        self.pictures = [gui.add_image(np.zeros(picture_size(f)[::-1] + (3,), np.uint8), label=f"camera {i + 1}",
                                       format="jpeg", jpeg_quality=90)
                         for i, f in enumerate(frames)]

    def _camera_controls(self, gui) -> None:
        s = self.session
        shift, turn = NUDGE_START
        with gui.add_folder("Nudge camera 2"):
            self.nudge_shift = self._control(gui.add_vector3(
                "Move dx, dy, dz", shift, step=0.005, hint="How far a nudge moves camera 2, in length units."))
            self.nudge_turn = self._control(gui.add_vector2(
                "Turn yaw°, pitch°", turn, step=0.5, hint="How far a nudge turns camera 2, in degrees."))
            self.nudge_button = self._control(gui.add_button(
                "Nudge camera 2", icon=viser.Icon.CAMERA,
                hint="Move camera 2 without telling the learner: its error rises and it re-learns. "
                     "The old pose stays drawn faintly."))
            self.restore_cameras_button = self._control(gui.add_button(
                "Restore cameras", icon=viser.Icon.CAMERA_OFF, hint="Put the cameras back where they were."))
        self._on_click(self.nudge_button, lambda _: self.nudge())
        self._on_click(self.restore_cameras_button, lambda _: self._do(s.restore_cameras))

    def _option_controls(self, gui) -> None:
        opt = self.session.snapshot().options
        c = self._control
        gui.add_markdown("Beyond the book: these shape the **next** network (press Reset in Learn).")
        self.sensor = c(gui.add_dropdown("Camera sensors", tuple(SENSOR_CHOICES.values()),
                                         initial_value=SENSOR_CHOICES[opt.sensor],
                                         hint="How the cameras report the end effector: exact (the book), or "
                                              "quantised to pixels, sub-pixel centroids, or with noise only."))
        self.pixels = c(gui.add_number("Pixels across", initial_value=opt.pixels, min=2, step=1,
                                       hint="Pixels across each camera sensor (not for ideal cameras)."))
        self.noise = c(gui.add_number("Image noise (px)", initial_value=opt.noise_px, min=0.0, step=0.1,
                                      hint="Gaussian noise on each image coordinate, in pixels."))
        self.relearn = c(gui.add_checkbox("Fast re-learning", opt.relearn,
                                          hint="Notice a change (arm or camera) from the images and re-learn "
                                               "quickly for a while."))
        self.rapid = c(gui.add_checkbox("Rapid learning", opt.rapid, hint="Learn in fewer movements: a head start for the "
                                        "schedules, replayed targets and a self-model from the moves (vmc.beyond.rapid)."))
        self.input_map = c(gui.add_dropdown("Input map", tuple(MAP_CHOICES.values()),
                                            initial_value=MAP_CHOICES[opt.input_map],
                                            hint="The book's Kohonen lattice, or a neural gas (nodes without a "
                                                 "lattice, neighbours by rank)."))
        self.options_text = gui.add_markdown("")
        sensors = {v: k for k, v in SENSOR_CHOICES.items()}
        maps = {v: k for k, v in MAP_CHOICES.items()}
        self._on_update(self.sensor, lambda e: self._set_option(sensor=sensors.get(e.target.value, e.target.value)))
        self._on_update(self.pixels, lambda e: self._set_option(pixels=e.target.value))
        self._on_update(self.noise, lambda e: self._set_option(noise_px=e.target.value))
        self._on_update(self.relearn, lambda e: self._set_option(relearn=bool(e.target.value)))
        self._on_update(self.rapid, lambda e: self._set_option(rapid=bool(e.target.value)))
        self._on_update(self.input_map, lambda e: self._set_option(input_map=maps.get(e.target.value, e.target.value)))

    def _map_controls(self, gui) -> None:
        c = self._control
        self.map_name = c(gui.add_text("Map name", "my-map", hint="a plain file name, saved in the maps folder"))
        self.save_button = c(gui.add_button("Save map", icon=viser.Icon.DEVICE_FLOPPY,
                                            hint="Save the current network (every node's w, θ, A and the step) "
                                                 "under this name."))
        self.load_button = c(gui.add_button("Load map", icon=viser.Icon.FOLDER_OPEN,
                                            hint="Replace the network by the saved map of this name."))
        names = self._list_maps()
        self.map_list = c(gui.add_dropdown("Saved maps", names or (NO_MAPS,),
                                           hint="The maps in the maps folder: picking one fills in its name."))
        self._on_click(self.save_button, lambda _: self.save_map(self.map_name.value))
        self._on_click(self.load_button, lambda _: (self.stop_reaching(), self.load_map(self.map_name.value)))
        self._on_update(self.map_list, lambda e: self._pick_map(e.target.value))

    def _schedule_controls(self, gui) -> None:
        sch = self.session.snapshot().schedules
        self.schedule_inputs = {}
        gui.add_markdown("Each value decays from *initial* at t = 0 to *final* at t_max, geometrically; "
                         "changes apply to the running learner.")
        for field in SCHEDULE_FIELDS:
            lo, hi, step = SCHEDULE_RANGES[field]
            for end in ("initial", "final"):
                key = f"{field}_{end}"
                value = getattr(getattr(sch, field), end)
                handle = self._control(gui.add_slider(
                    f"{SCHEDULE_WORDS[field]} {end}", min=lo, max=slider_top(hi, value), step=step,
                    initial_value=value, hint=f"{SCHEDULE_HINTS[field]} ({end} value)"))
                self._on_update(handle, lambda e, key=key: self._set_schedule(key, e.target.value))
                self.schedule_inputs[key] = handle
        self.t_max = self._control(gui.add_number(
            "Run length t_max", initial_value=sch.eps.t_max, min=min(1, sch.eps.t_max), step=100,
            hint="The step at which the schedules reach their final values and Run pauses. Far beyond the "
                 "book's 10 000, ε′ and σ′ stay near their initial values for thousands of steps, and a "
                 "network may diverge (its A_r run away; learning then stops and says so)."))
        self._on_update(self.t_max, lambda e: self._set_schedule("t_max", e.target.value))
        self.schedule_values = gui.add_markdown("")

    def _reach_controls(self, gui) -> None:
        ws = self.session.learner.config.workspace
        start = DRAG_START if ws.contains(np.array(DRAG_START)) else tuple(float(v) for v in
                                                                            (np.array(ws.low) + ws.high) / 2)
        gui.add_markdown("Drag the gizmo in the scene, or type a target: the arm reaches for it with the "
                         "learned map (a gross move, then one correction)." if not self.view_only else
                         "View-only page: the target cannot be moved.")
        self.reach_toggle = self._control(gui.add_checkbox(
            "Reach for the dragged target", False,
            hint="On: the arm shows its reach for the target instead of its learning moves. Run, Reset and "
                 "a new robot switch it off."))
        self.learn_toggle = self._control(gui.add_checkbox(
            "Learn while reaching", False, hint="Also take one learning step at each new target (inside the work space)."))
        self.target_input = self._control(gui.add_vector3(
            "Target x, y, z", start, step=0.01,
            hint="Type where the arm should reach (in the work space: "
                 f"x {ws.low[0]:g}..{ws.high[0]:g}, y {ws.low[1]:g}..{ws.high[1]:g}, z {ws.low[2]:g}..{ws.high[2]:g})."))
        self.trace_button = self._control(gui.add_button(
            "Trace the diagonal", icon=viser.Icon.LINE,
            hint="Fig. 11.10: move along the work space's diagonal with the learned map and report the "
                 "largest joint-angle jump."))
        self.reach_text = gui.add_markdown("")
        lim = REACH_MARGIN * ws.length
        # A view-only page has no gizmo to drag (transform controls cannot be disabled in viser).
        # Drawn over everything (no depth test) and kept near the work space, so that no camera's
        # image plane can hide it or take it out of reach.
        self.drag = self.server.scene.add_transform_controls(
            "/drag", scale=0.12 * ws.length / BOOK_LENGTH, disable_rotations=True, position=start, line_width=2.0,
            visible=not self.view_only, disable_axes=self.view_only, disable_sliders=self.view_only,
            depth_test=False, translation_limits=tuple((lo - lim, hi + lim) for lo, hi in zip(ws.low, ws.high)))
        self.server.scene.add_icosphere("/drag/ball", radius=0.01 * ws.length / BOOK_LENGTH, color=(230, 30, 40))
        self._on_update(self.reach_toggle,
                        lambda e: None if self._quiet else self.reach_to(self.drag.position if e.target.value else None))
        self._on_update(self.drag, lambda e: self.reach_to(e.target.position))
        self._on_update(self.target_input, lambda e: None if self._syncing else self.reach_to(e.target.value))
        self._on_click(self.trace_button, lambda _: self._do(self.session.trace_diagonal))

    # --- callbacks ----------------------------------------------------------------------------

    def _do(self, command, *args, _inputs: str | None = None, **kwargs):
        """Run a session command; a refused input becomes a one-line message in the status line,
        and the inputs of group `_inputs` (all when None) show the session's values again."""
        try:
            result = command(*args, **kwargs)
        except (ConfigError, ValueError) as exc:
            self.error = _first_line(exc)
            self._refused(_inputs)
            return None
        self.error = ""
        return result

    def _refused(self, inputs: str | None = None) -> None:
        """After a refused value: the inputs of that group (one of SYNCED, or all) show the
        session's values again (next update); the others keep what they show, which may be a
        value just sent whose callback has not run yet."""
        with self._stale_lock:
            self._stale.update(SYNCED if inputs is None else (inputs,))

    def _set_schedule(self, key: str, value: float) -> None:
        if self._syncing:
            return
        if key == "t_max":
            self._do(self.session.set_schedules, t_max=value, _inputs="schedules")
        else:
            self._do(self.session.set_schedules, **{key: value}, _inputs="schedules")

    def _set_speed(self, value) -> None:
        if self._syncing:
            return
        if not (isinstance(value, (int, float)) and math.isfinite(value) and 0.0 <= value <= SPEED_MAX):
            self.error = f"speed must lie in 0..{SPEED_MAX:g} on the slider (log10 steps/s), got {value}"
            self._refused("speed")
            return
        self._do(self.session.set_speed, speed_from_slider(value), _inputs="speed")

    def _set_option(self, **change) -> None:
        if self._syncing:
            return
        self._do(self.session.set_options, **change, _inputs="options")

    def nudge(self):
        """Move camera 2 by the panel's (dx, dy, dz) and turn it by (yaw°, pitch°)."""
        values = tuple(self.nudge_shift.value) + tuple(self.nudge_turn.value)
        return self._do(self.session.shift_camera, 1, *values)

    # --- saved maps ---------------------------------------------------------------------------

    def _map_path(self, name) -> Path:
        """The checked path of map `name` (a plain file name) inside the maps folder."""
        return safe_map_path(self.maps_dir, name)

    def _hide_folder(self, message: str) -> str:
        """A message without the server's own path of the maps folder (visitors need not see it)."""
        for root in {str(self.maps_dir.resolve()), str(self.maps_dir)}:
            message = message.replace(root + os.sep, "").replace(root, "maps folder")
        return message

    def save_map(self, name):
        """Save the current network as `name` in the maps folder (created when first needed)."""
        try:
            path = self._map_path(name)
            self.maps_dir.mkdir(parents=True, exist_ok=True)
            written = self.session.save_map(path)
        except (MapFileError, ConfigError, ValueError, OSError) as exc:
            self.error = self._hide_folder(_first_line(exc))
            return None
        self.error = ""
        self._refresh_maps(select=written.name)
        return written

    def load_map(self, name):
        """Load map `name` from the maps folder; a bad name or file is one line and changes nothing."""
        try:
            path = self._map_path(name)
            learner = self.session.load_map(path)
        except (MapFileError, ConfigError, ValueError, OSError) as exc:
            self.error = self._hide_folder(_first_line(exc))
            return None
        self.error = ""
        return learner

    def _pick_map(self, name: str) -> None:
        if not self._syncing and name != NO_MAPS:
            self.map_name.value = name

    def _list_maps(self) -> tuple[str, ...]:
        try:
            return tuple(list_maps(self.maps_dir))
        except OSError:
            return ()

    def _refresh_maps(self, select: str | None = None) -> None:
        names = self._list_maps() or (NO_MAPS,)
        self._maps_time = time.monotonic()
        if names == tuple(self.map_list.options) and (select is None or self.map_list.value == select):
            return
        self._syncing = True
        try:
            self.map_list.options = names
            if select in names:
                self.map_list.value = select
        finally:
            self._syncing = False

    def reach_to(self, xyz) -> Reach | None:
        """Reach for xyz with the learned map (what dragging the target does); None stops reaching."""
        if self.view_only:
            self.refused += 1
            return None
        if xyz is not None and not np.allclose(self.drag.position, xyz):
            self.drag.position = tuple(float(v) for v in xyz)  # when called from Python, move the gizmo too
        if xyz is not None and not np.allclose(self.target_input.value, xyz):
            self._syncing = True  # show a dragged target in the x, y, z inputs without reaching twice
            try:
                self.target_input.value = tuple(float(v) for v in xyz)
            finally:
                self._syncing = False
        if xyz is not None and not self.reach_toggle.value:
            self._quiet = True  # switch reaching on without its callback reaching for the old spot
            try:
                self.reach_toggle.value = True
            finally:
                self._quiet = False
        return self._do(self.session.set_reach_target, xyz, learn=bool(self.learn_toggle.value))

    def stop_reaching(self) -> None:
        """Leave the reaching mode (Run, Reset, another robot or seed, a loaded map, a reload)."""
        if self.reach_toggle.value:
            self._quiet = True
            try:
                self.reach_toggle.value = False
            finally:
                self._quiet = False
        self.session.set_reach_target(None)

    def run(self) -> None:
        """Run: training shows the learning moves again, so reaching stops."""
        self.stop_reaching()
        self._do(self.session.run)

    def _renew(self, command, *args, **kwargs):
        """A command that replaces the network: the reach of the old one means nothing for it."""
        self.stop_reaching()
        return self._do(command, *args, **kwargs)

    # --- display ------------------------------------------------------------------------------

    def update(self, snap, drawings) -> None:
        t_max = snap.schedules.end_step
        self.progress.content = progress_line(snap)
        self.progress_bar.value = 100.0 * min(1.0, snap.t / t_max)
        self.message.content = self._message_line(snap)
        values = " · ".join(f"{SCHEDULE_LABELS[f]} = {snap.schedule_values[f]:.4g}" for f in SCHEDULE_FIELDS)
        self.schedule_values.content = f"now (t = {snap.t}): {values}"
        self._show_plot(snap)
        off = self.view_only
        self.run_button.disabled = snap.running or off
        self.pause_button.disabled = not snap.running or off
        self.extend_button.disabled = snap.extended or off  # extending twice changes nothing
        self.restore_button.disabled = not snap.extended or off
        self.restore_cameras_button.disabled = not snap.cameras_moved or off
        self.reach_text.content = reach_text(snap.reach) if self.reach_toggle.value else (
            "Not reaching: the arm shows its learning moves.")
        self.options_text.content = (f"**Next network** (Reset): {snap.options.describe()}.  \n"
                                     f"This one: {snap.network}" + (", a camera moved" if snap.cameras_moved else "") + ".")
        self._sync_inputs(snap)
        if time.monotonic() - self._maps_time >= MAPS_PERIOD:
            self._refresh_maps()
        key = (snap.t, snap.generation, snap.arm_version, self.show_crosses.value, self.show_tripods.value,
               None if snap.reach is None else tuple(snap.reach.target), snap.cameras, self.frames)
        now = time.monotonic()
        if key != self._picture_key and now - self._picture_time >= PICTURE_PERIOD:
            self._picture_key, self._picture_time = key, now
            for i, (handle, drawing, frame) in enumerate(zip(self.pictures, drawings, self.frames)):
                handle.image = render(drawing, frame, f"camera {i + 1}: lattice at t = {snap.t}")

    def _show_plot(self, snap) -> None:
        spec = error_plot.plot_spec(snap)
        if spec["series"] != self._plot_series:  # a new kind of mark: a new legend entry
            self._plot_series = spec["series"]
            self.plot.series = spec["series"]
        self.plot.scales = spec["scales"]
        self.plot.data = spec["data"]

    def _message_line(self, snap) -> str:
        """The newest of: what the session last said, and the reach feedback; a refused input first."""
        reach = None if snap.reach is None else tuple(snap.reach.target)
        said_message, said_reach = self._said
        if snap.message != said_message:
            self._latest = snap.message
        elif reach != said_reach or (reach is not None and self._latest is None):
            self._latest = None  # the reach feedback is the news
        if reach is None and self._latest is None:
            self._latest = snap.message
        self._said = (snap.message, reach)
        if self.error:
            return f"⚠ {bounded(self.error)}"
        if self._latest is None:
            return bounded("Reaching: " + reach_text(snap.reach))
        return bounded(self._latest) or " "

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
        self._syncing = True
        try:
            if snap.schedules != self._synced_schedules or "schedules" in stale:
                for key, handle in self.schedule_inputs.items():
                    field, end = key.rsplit("_", 1)
                    value = getattr(getattr(snap.schedules, field), end)
                    handle.max = slider_top(SCHEDULE_RANGES[field][1], value)  # a loaded map's σ = 8 fits too
                    handle.value = value
                self.t_max.value = snap.schedules.eps.t_max
            if tuple(self.robot.options) != snap.robots:
                self.robot.options = snap.robots
            if (snap.robots, snap.robot) != (robots, robot) or "robot" in stale:
                self.robot.value = snap.robot
            if snap.seed != seed or "seed" in stale:
                self.seed.value = snap.seed
            if snap.speed != speed or "speed" in stale:
                self.speed.value = SPEED_MAX if snap.speed is None else min(SPEED_MAX, max(0.0, math.log10(snap.speed)))
            if snap.options != options or "options" in stale:
                opt = snap.options
                self.sensor.value = SENSOR_CHOICES[opt.sensor]
                self.pixels.value = opt.pixels
                self.noise.value = opt.noise_px
                self.relearn.value = opt.relearn
                self.rapid.value = opt.rapid
                self.input_map.value = MAP_CHOICES[opt.input_map]
        finally:
            self._syncing = False
        self._synced_schedules = snap.schedules
        self._synced = synced


def slider_top(default: float, value: float) -> float:
    """The slider's upper end: its default, or above `value` when a configuration lies beyond it
    (a valid configuration never crashes the panel)."""
    if value <= default:
        return float(default)
    unit = 10.0 ** math.floor(math.log10(value * 1.5))
    return math.ceil(value * 1.5 / unit) * unit  # 8 -> 20, 1000 -> 2000


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def progress_line(snap) -> str:
    """Two lines: step of t_max, state, steps/s and time left; the latest errors and when measured."""
    t_max = snap.schedules.end_step
    head = f"**step {snap.t} of {t_max}**"
    if snap.running:
        state = f"{snap.rate:,.0f} steps/s" if snap.rate > 0 else "starting…"
        if snap.t < t_max and snap.rate > 0:
            state += f" · {_duration((t_max - snap.t) / snap.rate)} left"
        elif snap.t >= t_max:
            state += " · past t_max, until Pause"
    else:
        state = "done: at t_max" if snap.t == t_max else ("paused" if snap.t < t_max else "paused, past t_max")
    steps, gross, corrected = snap.history
    arm = f"{snap.robot}, seed {snap.seed}" + (", last segment extended" if snap.extended else "")
    if len(steps):
        errors = (f"error {_figure(gross[-1])} after the gross move, {_figure(corrected[-1])} after 1 correction "
                  f"(at step {int(steps[-1])})")
    else:
        errors = "no error measured yet"
    return f"{head} · {state}  \n{errors} · {arm}"


def _figure(x: float) -> str:
    """An error for the page: four decimals, or words for a value that is not finite (divergence)."""
    return f"{x:.4f}" if math.isfinite(x) else "not finite (diverged)"


def reach_text(reach: Reach | None) -> str:
    if reach is None:
        return "The target is not seen by both cameras: nothing to reach for."
    where = "inside the work space" if reach.inside_workspace else "**outside the work space** (the map was not trained there)"
    return (f"Winner node **{reach.winner}** · remaining distance {_figure(reach.errors[-1])} "
            f"(gross move {_figure(reach.errors[0])}) · target {where}")
