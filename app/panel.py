"""The control panel: buttons, schedules, speed, robot and seed, error plot, camera pictures, reaching.

Callbacks are small closures that call one `Session` command each (the session takes its lock);
errors from bad input go to the status line as one sentence. `Panel.update(snapshot)` is called
by the push loop and only writes to display elements.
"""

from __future__ import annotations

import time

import numpy as np
import viser

from vmc import ConfigError

from .picture import picture_size, render
from .session import ROBOTS, SCHEDULE_FIELDS, Reach, Session

SPEED_MAX = 4.0  # the speed slider is log10(steps/s); its top end means "as fast as it goes"
SCHEDULE_LABELS = {"eps": "ε", "eps_out": "ε'", "sigma": "σ", "sigma_out": "σ'"}
SCHEDULE_RANGES = {"eps": (0.0, 1.0, 0.005), "eps_out": (0.0, 1.0, 0.005),
                   "sigma": (0.0, 6.0, 0.01), "sigma_out": (0.0, 6.0, 0.01)}
PICTURE_PERIOD = 0.2  # s between panel picture updates (the 3-D views update at the push rate)
DRAG_START = (0.3, 0.0, 0.12)


def speed_from_slider(value: float) -> float | None:
    """Steps per second for a slider value; None (as fast as it goes) at the top."""
    return None if value >= SPEED_MAX else float(10.0 ** value)


class Panel:
    """All GUI elements and their callbacks."""

    def __init__(self, server: viser.ViserServer, session: Session, frames):
        self.server, self.session, self.frames = server, session, frames
        self.error = ""  # the last refused input, shown in the status line
        self._synced_schedules = session.snapshot().schedules
        self._syncing = False
        self._quiet = False
        self._picture_time = 0.0
        self._picture_key = None
        gui = server.gui
        self.status = gui.add_markdown("starting…")
        with gui.add_folder("Learning"):
            self._learning_controls(gui)
        with gui.add_folder("Arm"):
            self.extend_button = gui.add_button("Extend last segment", icon=viser.Icon.ARROWS_MAXIMIZE)
            self.restore_button = gui.add_button("Restore segment", icon=viser.Icon.ARROWS_MINIMIZE)
            self.trace_button = gui.add_button("Trace the diagonal", icon=viser.Icon.LINE)
            self.extend_button.on_click(lambda _: self._do(session.extend))
            self.restore_button.on_click(lambda _: self._do(session.restore))
            self.trace_button.on_click(lambda _: self._do(session.trace_diagonal))
        with gui.add_folder("Positioning error"):
            self.plot = gui.add_uplot(data=_plot_data(session.snapshot()), series=_SERIES,
                                      scales={"x": {"time": False}, "y": {"distr": 3}},
                                      legend={"show": True}, aspect=1.6)
        with gui.add_folder("Camera views"):
            self.show_crosses = gui.add_checkbox("θ_r crosses + error lines", False)
            self.show_tripods = gui.add_checkbox("Jacobian tripods", False)
            self.pictures = [gui.add_image(np.zeros(picture_size(f)[::-1] + (3,), np.uint8), label=f"camera {i + 1}",
                                           format="jpeg", jpeg_quality=90)
                             for i, f in enumerate(frames)]
        with gui.add_folder("Reach for the target"):
            self._reach_controls(gui)
        with gui.add_folder("Schedules", expand_by_default=True):
            self._schedule_controls(gui)

    # --- building -----------------------------------------------------------------------------

    def _learning_controls(self, gui) -> None:
        s = self.session
        self.step_button = gui.add_button("Step", icon=viser.Icon.PLAYER_TRACK_NEXT)
        self.run_button = gui.add_button("Run", icon=viser.Icon.PLAYER_PLAY)
        self.pause_button = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE)
        self.speed = gui.add_slider("Steps/s (log10)", min=0.0, max=SPEED_MAX, step=0.25, initial_value=SPEED_MAX,
                                    marks=((0, "1"), (1, "10"), (2, "100"), (3, "1k"), (4, "max")))
        self.robot = gui.add_dropdown("Robot", ROBOTS, initial_value=s.robot)
        self.seed = gui.add_number("Seed", initial_value=s.seed, min=0, step=1)
        self.reset_button = gui.add_button("Reset", icon=viser.Icon.REFRESH)
        self.book_button = gui.add_button("Reproduce the book", icon=viser.Icon.BOOK)
        self.step_button.on_click(lambda _: self._do(s.step, 1))
        self.run_button.on_click(lambda _: self._do(s.run))
        self.pause_button.on_click(lambda _: self._do(s.pause))
        self.speed.on_update(lambda e: self._do(s.set_speed, speed_from_slider(e.target.value)))
        self.robot.on_update(lambda e: self._do(s.reset, robot=e.target.value))
        self.seed.on_update(lambda e: self._do(s.reset, seed=e.target.value))
        self.reset_button.on_click(lambda _: self._do(s.reset, robot=self.robot.value, seed=self.seed.value))
        self.book_button.on_click(lambda _: self._do(s.reproduce_book))

    def _schedule_controls(self, gui) -> None:
        sch = self.session.snapshot().schedules
        self.schedule_inputs = {}
        for field in SCHEDULE_FIELDS:
            lo, hi, step = SCHEDULE_RANGES[field]
            for end in ("initial", "final"):
                key = f"{field}_{end}"
                handle = gui.add_slider(f"{SCHEDULE_LABELS[field]} {end}", min=lo, max=hi, step=step,
                                        initial_value=getattr(getattr(sch, field), end))
                handle.on_update(lambda e, key=key: self._set_schedule(key, e.target.value))
                self.schedule_inputs[key] = handle
        self.t_max = gui.add_number("t_max", initial_value=sch.eps.t_max, min=1, step=100)
        self.t_max.on_update(lambda e: self._set_schedule("t_max", e.target.value))
        self.schedule_values = gui.add_markdown("")

    def _reach_controls(self, gui) -> None:
        self.reach_toggle = gui.add_checkbox("Reach for the dragged target", False)
        self.learn_toggle = gui.add_checkbox("Learn while reaching", False)
        self.reach_text = gui.add_markdown("Drag the gizmo in the scene: the arm reaches for it with the learned map.")
        self.drag = self.server.scene.add_transform_controls(
            "/drag", scale=0.12, disable_rotations=True, position=DRAG_START, line_width=2.0)
        self.server.scene.add_icosphere("/drag/ball", radius=0.01, color=(230, 30, 40))
        self.reach_toggle.on_update(
            lambda e: None if self._quiet else self.reach_to(self.drag.position if e.target.value else None))

        @self.drag.on_update
        def _(event) -> None:
            self.reach_to(event.target.position)

    # --- callbacks ----------------------------------------------------------------------------

    def _do(self, command, *args, **kwargs):
        """Run a session command; a refused input becomes a one-line message in the status line."""
        try:
            result = command(*args, **kwargs)
        except (ConfigError, ValueError) as exc:
            self.error = str(exc).splitlines()[0]
            return None
        self.error = ""
        return result

    def _set_schedule(self, key: str, value: float) -> None:
        if self._syncing:
            return
        if key == "t_max":
            self._do(self.session.set_schedules, t_max=value)
        else:
            self._do(self.session.set_schedules, **{key: value})

    def reach_to(self, xyz) -> Reach | None:
        """Reach for xyz with the learned map (what dragging the target does); None stops reaching."""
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
        self.run_button.disabled = snap.running
        self.pause_button.disabled = not snap.running
        if self.reach_toggle.value:
            self.reach_text.content = reach_text(snap.reach)
        self._sync_inputs(snap)
        key = (snap.t, snap.generation, snap.arm_version, self.show_crosses.value, self.show_tripods.value,
               None if snap.reach is None else tuple(snap.reach.target))
        now = time.monotonic()
        if key != self._picture_key and now - self._picture_time >= PICTURE_PERIOD:
            self._picture_key, self._picture_time = key, now
            for i, (handle, drawing, frame) in enumerate(zip(self.pictures, drawings, self.frames)):
                handle.image = render(drawing, frame, f"camera {i + 1}: lattice at t = {snap.t}")

    def _sync_inputs(self, snap) -> None:
        """Show schedules set elsewhere (a book run, another tab) without re-sending them."""
        if snap.schedules == self._synced_schedules:
            return
        self._syncing = True
        try:
            for key, handle in self.schedule_inputs.items():
                field, end = key.rsplit("_", 1)
                handle.value = getattr(getattr(snap.schedules, field), end)
            self.t_max.value = snap.schedules.eps.t_max
        finally:
            self._syncing = False
        self._synced_schedules = snap.schedules


def status_line(snap, error: str = "") -> str:
    """One line: step count, latest errors, speed, state, and any message."""
    steps, gross, corrected = snap.history
    parts = [f"**step {snap.t}**"]
    if len(steps):
        parts.append(f"error {gross[-1]:.4f} gross / {corrected[-1]:.4f} after 1 correction")
    parts.append(f"{snap.rate:,.0f} steps/s" if snap.running else "paused")
    parts.append(f"{snap.robot}, seed {snap.seed}" + (", last segment extended" if snap.extended else ""))
    if error:
        parts.append(f"⚠ {error}")
    elif snap.message:
        parts.append(snap.message)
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
)


def _plot_data(snap) -> tuple[np.ndarray, ...]:
    """(steps, gross, corrected, extension marks, restore marks); marks sit on the first point after a change."""
    steps, gross, corrected = snap.history
    marks = {kind: np.full(len(steps), np.nan) for kind in ("extend", "restore")}
    for step, kind in snap.marks:
        idx = np.flatnonzero(steps == step)
        if len(idx):
            marks[kind][idx[-1]] = corrected[idx[-1]]
    return steps, gross, corrected, marks["extend"], marks["restore"]
