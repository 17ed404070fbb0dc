"""The control panel: buttons, schedules, speed, robot and seed, error plot, camera pictures, reaching,
camera nudges, saved maps, and the options of the next network.

Callbacks are small closures that call one `Session` command each (the session takes its lock);
errors from bad input go to the status line as one sentence, and the input shows the session's
value again. Every control is registered through `Panel._on`, which refuses to act on a view-only
page (the controls are also disabled there, but a disabled handle still fires its callbacks when
a client or Python sets it). `Panel.update(snapshot)` is called by the push loop and only writes
to display elements.

Map names from the browser are plain file names, checked by `vmc.persistence.safe_map_path`
against the maps folder: nothing a browser sends reads or writes anywhere else.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np
import viser

from vmc import ConfigError
from vmc.checks import first_line as _first_line
from vmc.config import BOOK_LENGTH
from vmc.persistence import MapFileError, list_maps, safe_map_path

from .guard import LatestWins, bounded
from .picture import picture_size, render
from .session import SCHEDULE_FIELDS, Reach, Session

SPEED_MAX = 4.0  # the speed slider is log10(steps/s); its top end means "as fast as it goes"
SCHEDULE_LABELS = {"eps": "ε", "eps_out": "ε'", "sigma": "σ", "sigma_out": "σ'"}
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


def speed_from_slider(value: float) -> float | None:
    """Steps per second for a slider value; None (as fast as it goes) at the top."""
    return None if value >= SPEED_MAX else float(10.0 ** value)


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
        self.error = ""  # the last refused input, shown in the status line
        snap = session.snapshot()
        self._synced_schedules = snap.schedules
        self._synced = (snap.robots, snap.robot, snap.seed, snap.options, snap.speed)
        self._syncing = False
        self._quiet = False
        self._picture_time = 0.0
        self._picture_key = None
        self._maps_time = 0.0
        gui = server.gui
        self.status = gui.add_markdown("starting…")
        with gui.add_folder("Learning"):
            self._learning_controls(gui)
        with gui.add_folder("Arm"):
            self.extend_button = self._control(gui.add_button("Extend last segment", icon=viser.Icon.ARROWS_MAXIMIZE))
            self.restore_button = self._control(gui.add_button("Restore segment", icon=viser.Icon.ARROWS_MINIMIZE))
            self.trace_button = self._control(gui.add_button("Trace the diagonal", icon=viser.Icon.LINE))
            self._on_click(self.extend_button, lambda _: self._do(session.extend))
            self._on_click(self.restore_button, lambda _: self._do(session.restore))
            self._on_click(self.trace_button, lambda _: self._do(session.trace_diagonal))
        with gui.add_folder("Positioning error"):
            self.plot = gui.add_uplot(data=_plot_data(session.snapshot()), series=_SERIES,
                                      scales={"x": {"time": False}, "y": {"distr": 3}},
                                      legend={"show": True}, aspect=1.6)
        with gui.add_folder("Camera views"):
            self.show_crosses = self._control(gui.add_checkbox("θ_r crosses + error lines", False))
            self.show_tripods = self._control(gui.add_checkbox("Jacobian tripods", False))
            self.shadows = self._control(gui.add_checkbox(
                "Shadows", bool(shadows), hint="Shadows in the 3-D scene. Without a GPU (software WebGL) "
                "a browser draws nearly twice as many frames per second without them."))
            self._set_shadows(bool(shadows))
            self._on_update(self.shadows, lambda e: self._set_shadows(e.target.value))
            self.pictures = [gui.add_image(np.zeros(picture_size(f)[::-1] + (3,), np.uint8), label=f"camera {i + 1}",
                                           format="jpeg", jpeg_quality=90)
                             for i, f in enumerate(frames)]
        with gui.add_folder("Reach for the target"):
            self._reach_controls(gui)
        with gui.add_folder("Nudge camera 2"):
            self._camera_controls(gui)
        with gui.add_folder("Schedules", expand_by_default=True):
            self._schedule_controls(gui)
        with gui.add_folder("Next network (at Reset)", expand_by_default=False):
            self._option_controls(gui)
        with gui.add_folder("Maps", expand_by_default=False):
            self._map_controls(gui)
        if self.view_only:
            for handle in self.controls:
                handle.disabled = True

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
        self.step_button = c(gui.add_button("Step", icon=viser.Icon.PLAYER_TRACK_NEXT))
        self.run_button = c(gui.add_button("Run", icon=viser.Icon.PLAYER_PLAY))
        self.pause_button = c(gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE))
        self.speed = c(gui.add_slider("Steps/s (log10)", min=0.0, max=SPEED_MAX, step=0.25, initial_value=SPEED_MAX,
                                      marks=((0, "1"), (1, "10"), (2, "100"), (3, "1k"), (4, "max"))))
        self.robot = c(gui.add_dropdown("Robot", s.robots, initial_value=s.robot))
        self.seed = c(gui.add_number("Seed", initial_value=s.seed, min=0, step=1))
        self.reset_button = c(gui.add_button("Reset", icon=viser.Icon.REFRESH))
        self.book_button = c(gui.add_button("Reproduce the book", icon=viser.Icon.BOOK))
        self._on_click(self.step_button, lambda _: self._do(s.step, 1))
        self._on_click(self.run_button, lambda _: self._do(s.run))
        self._on_click(self.pause_button, lambda _: self._do(s.pause))
        self._on_update(self.speed, lambda e: self._set_speed(e.target.value))
        self._on_update(self.robot, lambda e: None if self._syncing else self._do(s.reset, robot=e.target.value))
        self._on_update(self.seed, lambda e: None if self._syncing else self._do(s.reset, seed=e.target.value))
        self._on_click(self.reset_button, lambda _: self._do(s.reset, robot=self.robot.value, seed=self.seed.value))
        self._on_click(self.book_button, lambda _: self._do(s.reproduce_book))

    def _camera_controls(self, gui) -> None:
        s = self.session
        shift, turn = NUDGE_START
        self.nudge_shift = self._control(gui.add_vector3("Move dx, dy, dz", shift, step=0.005))
        self.nudge_turn = self._control(gui.add_vector2("Turn yaw°, pitch°", turn, step=0.5))
        self.nudge_button = self._control(gui.add_button("Nudge camera 2", icon=viser.Icon.CAMERA))
        self.restore_cameras_button = self._control(gui.add_button("Restore cameras", icon=viser.Icon.CAMERA_OFF))
        self._on_click(self.nudge_button, lambda _: self.nudge())
        self._on_click(self.restore_cameras_button, lambda _: self._do(s.restore_cameras))

    def _option_controls(self, gui) -> None:
        opt = self.session.snapshot().options
        c = self._control
        self.sensor = c(gui.add_dropdown("Camera sensors", tuple(SENSOR_CHOICES.values()),
                                         initial_value=SENSOR_CHOICES[opt.sensor]))
        self.pixels = c(gui.add_number("Pixels across", initial_value=opt.pixels, min=2, step=1))
        self.noise = c(gui.add_number("Image noise (px)", initial_value=opt.noise_px, min=0.0, step=0.1))
        self.relearn = c(gui.add_checkbox("Fast re-learning", opt.relearn))
        self.rapid = c(gui.add_checkbox("Rapid learning", opt.rapid, hint="head start of the schedules and a "
                                        "memory of the moves for the poses (vmc.rapid)"))
        self.input_map = c(gui.add_dropdown("Input map", tuple(MAP_CHOICES.values()),
                                            initial_value=MAP_CHOICES[opt.input_map]))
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
        self.save_button = c(gui.add_button("Save map", icon=viser.Icon.DEVICE_FLOPPY))
        self.load_button = c(gui.add_button("Load map", icon=viser.Icon.FOLDER_OPEN))
        names = self._list_maps()
        self.map_list = c(gui.add_dropdown("Saved maps", names or (NO_MAPS,)))
        self._on_click(self.save_button, lambda _: self.save_map(self.map_name.value))
        self._on_click(self.load_button, lambda _: self.load_map(self.map_name.value))
        self._on_update(self.map_list, lambda e: self._pick_map(e.target.value))

    def _schedule_controls(self, gui) -> None:
        sch = self.session.snapshot().schedules
        self.schedule_inputs = {}
        for field in SCHEDULE_FIELDS:
            lo, hi, step = SCHEDULE_RANGES[field]
            for end in ("initial", "final"):
                key = f"{field}_{end}"
                value = getattr(getattr(sch, field), end)
                handle = self._control(gui.add_slider(f"{SCHEDULE_LABELS[field]} {end}", min=lo,
                                                      max=slider_top(hi, value), step=step, initial_value=value))
                self._on_update(handle, lambda e, key=key: self._set_schedule(key, e.target.value))
                self.schedule_inputs[key] = handle
        self.t_max = self._control(gui.add_number("t_max", initial_value=sch.eps.t_max, min=min(1, sch.eps.t_max),
                                                  step=100))
        self._on_update(self.t_max, lambda e: self._set_schedule("t_max", e.target.value))
        self.schedule_values = gui.add_markdown("")

    def _reach_controls(self, gui) -> None:
        self.reach_toggle = self._control(gui.add_checkbox("Reach for the dragged target", False))
        self.learn_toggle = self._control(gui.add_checkbox("Learn while reaching", False))
        self.reach_text = gui.add_markdown("Drag the gizmo in the scene: the arm reaches for it with the learned map."
                                           if not self.view_only else "View-only page: the target cannot be dragged.")
        ws = self.session.learner.config.workspace
        start = DRAG_START if ws.contains(np.array(DRAG_START)) else tuple(float(v) for v in
                                                                            (np.array(ws.low) + ws.high) / 2)
        # A view-only page has no gizmo to drag (transform controls cannot be disabled in viser).
        self.drag = self.server.scene.add_transform_controls(
            "/drag", scale=0.12 * ws.length / BOOK_LENGTH, disable_rotations=True, position=start, line_width=2.0,
            visible=not self.view_only, disable_axes=self.view_only, disable_sliders=self.view_only)
        self.server.scene.add_icosphere("/drag/ball", radius=0.01 * ws.length / BOOK_LENGTH, color=(230, 30, 40))
        self._on_update(self.reach_toggle,
                        lambda e: None if self._quiet else self.reach_to(self.drag.position if e.target.value else None))
        self._on_update(self.drag, lambda e: self.reach_to(e.target.position))

    # --- callbacks ----------------------------------------------------------------------------

    def _do(self, command, *args, **kwargs):
        """Run a session command; a refused input becomes a one-line message in the status line."""
        try:
            result = command(*args, **kwargs)
        except (ConfigError, ValueError) as exc:
            self.error = _first_line(exc)
            self._refused()
            return None
        self.error = ""
        return result

    def _refused(self) -> None:
        """After a refused value: show the session's values in the inputs again (next update)."""
        self._synced_schedules = None
        self._synced = None

    def _set_schedule(self, key: str, value: float) -> None:
        if self._syncing:
            return
        if key == "t_max":
            self._do(self.session.set_schedules, t_max=value)
        else:
            self._do(self.session.set_schedules, **{key: value})

    def _set_speed(self, value) -> None:
        if self._syncing:
            return
        if not (isinstance(value, (int, float)) and math.isfinite(value) and 0.0 <= value <= SPEED_MAX):
            self.error = f"speed must lie in 0..{SPEED_MAX:g} on the slider (log10 steps/s), got {value}"
            self._refused()
            return
        self._do(self.session.set_speed, speed_from_slider(value))

    def _set_option(self, **change) -> None:
        if self._syncing:
            return
        self._do(self.session.set_options, **change)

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
        if xyz is not None and not self.reach_toggle.value:
            self._quiet = True  # switch reaching on without its callback reaching for the old spot
            try:
                self.reach_toggle.value = True
            finally:
                self._quiet = False
        return self._do(self.session.set_reach_target, xyz, learn=bool(self.learn_toggle.value))

    # --- display ------------------------------------------------------------------------------

    def update(self, snap, drawings) -> None:
        self.status.content = status_line(snap, self.error)
        values = " · ".join(f"{SCHEDULE_LABELS[f]} = {snap.schedule_values[f]:.4g}" for f in SCHEDULE_FIELDS)
        self.schedule_values.content = f"now (t = {snap.t}): {values}"
        self.plot.data = _plot_data(snap)
        self.run_button.disabled = snap.running or self.view_only
        self.pause_button.disabled = not snap.running or self.view_only
        if self.reach_toggle.value:
            self.reach_text.content = reach_text(snap.reach)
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

    def _sync_inputs(self, snap) -> None:
        """Show values set elsewhere (a book run, a loaded map, another tab, a refused input)
        without re-sending them to the session."""
        synced = (snap.robots, snap.robot, snap.seed, snap.options, snap.speed)
        if snap.schedules == self._synced_schedules and synced == self._synced:
            return
        self._syncing = True
        try:
            for key, handle in self.schedule_inputs.items():
                field, end = key.rsplit("_", 1)
                value = getattr(getattr(snap.schedules, field), end)
                handle.max = slider_top(SCHEDULE_RANGES[field][1], value)  # a loaded map's σ = 8 fits too
                handle.value = value
            self.t_max.value = snap.schedules.eps.t_max
            if tuple(self.robot.options) != snap.robots:
                self.robot.options = snap.robots
            self.robot.value = snap.robot
            self.seed.value = snap.seed
            self.speed.value = SPEED_MAX if snap.speed is None else min(SPEED_MAX, max(0.0, math.log10(snap.speed)))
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


def status_line(snap, error: str = "") -> str:
    """One line: step count, latest errors, speed, state, and any message."""
    steps, gross, corrected = snap.history
    parts = [f"**step {snap.t}**"]
    if len(steps):
        parts.append(f"error {gross[-1]:.4f} gross / {corrected[-1]:.4f} after 1 correction")
    parts.append(f"{snap.rate:,.0f} steps/s" if snap.running else "paused")
    parts.append(f"{snap.robot}, seed {snap.seed}" + (", last segment extended" if snap.extended else ""))
    if error:
        parts.append(f"⚠ {bounded(error)}")
    elif snap.message:
        parts.append(bounded(snap.message))
    return " · ".join(parts)


def reach_text(reach: Reach | None) -> str:
    if reach is None:
        return "The target is not seen by both cameras: nothing to reach for."
    where = "inside the work space" if reach.inside_workspace else "**outside the work space** (the map was not trained there)"
    return (f"Winner node **{reach.winner}** · remaining distance {reach.errors[-1]:.4f} "
            f"(gross move {reach.errors[0]:.4f}) · target {where}")


_SERIES = (
    {"label": "step"},
    {"label": "gross", "stroke": "#e8891a", "width": 1.5},
    {"label": "1 correction", "stroke": "#1e9e3c", "width": 1.5},
    {"label": "extend", "stroke": "rgba(0,0,0,0)", "points": {"show": True, "size": 9, "stroke": "#d62728", "fill": "#d62728"}},
    {"label": "restore", "stroke": "rgba(0,0,0,0)", "points": {"show": True, "size": 9, "stroke": "#555", "fill": "#555"}},
    {"label": "camera", "stroke": "rgba(0,0,0,0)", "points": {"show": True, "size": 9, "stroke": "#3c78c8", "fill": "#3c78c8"}},
    {"label": "noticed", "stroke": "rgba(0,0,0,0)", "points": {"show": True, "size": 7, "stroke": "#8e44ad", "fill": "#fff"}},
)
MARK_KINDS = ("extend", "restore", "camera", "noticed")  # "noticed": fast re-learning's change alarm


def _plot_data(snap) -> tuple[np.ndarray, ...]:
    """(steps, gross, corrected, and one series per kind of change); marks sit on the first point after a change
    (the evaluation made right after it, or the next one for an alarm, which comes between evaluations)."""
    steps, gross, corrected = snap.history
    marks = {kind: np.full(len(steps), np.nan) for kind in MARK_KINDS}
    for step, kind in snap.marks:
        idx = np.flatnonzero(steps == step)
        idx = idx[-1:] if len(idx) else np.flatnonzero(steps > step)[:1]
        if len(idx) and kind in marks:
            marks[kind][idx[0]] = corrected[idx[0]]
    return (steps, gross, corrected) + tuple(marks[kind] for kind in MARK_KINDS)
