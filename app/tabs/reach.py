"""The Reach tab: the arm reaches for a target with the learned map (a gross move, then one correction).

The target is a gizmo dragged in the 3-D scene or three numbers typed in; "Reach for the dragged
target" switches between the reach and the learning moves; "Learn while reaching" also takes one
learning step at each new target; "Trace the diagonal" plays Fig. 11.10. Dragging, typing and the
checkbox are kept in agreement without reaching twice (`reach_to`).

A target lies within the work space grown by a tenth of its length (app/commands/reach.py): a
typed one beyond is refused and the inputs show the target in force again; a dragged one is held at
that edge, and the gizmo is put there when the drag ends. The gizmo keeps its size on the screen
(about 120 px, whatever the robot's size and the view's distance) and is drawn over everything.
"""

from __future__ import annotations

import contextlib

import numpy as np
import viser

from vmc.core.checks import first_line
from vmc.world.workspace import BOOK_LENGTH

from ..commands.reach import reach_limits
from ..state import Reach
from ..words import error_text

DRAG_START = (0.3, 0.0, 0.12)
GIZMO_PIXELS = 120  # the gizmo's size on the screen


class ReachTab:
    """The reach target (gizmo and inputs), the reaching mode, and the traced diagonal."""

    def __init__(self, panel, gui):
        self.panel = panel
        self._quiet = False  # the reach checkbox is being set from here: its callback must not reach
        c = panel.control
        ws = panel.session.learner.config.workspace
        start = DRAG_START if ws.contains(np.array(DRAG_START)) else tuple(float(v) for v in
                                                                            (np.array(ws.low) + ws.high) / 2)
        gui.add_markdown("Drag the gizmo in the scene, or type a target: the arm reaches for it with the "
                         "learned map (a gross move, then one correction)." if not panel.view_only else
                         "View-only page: the target cannot be moved.")
        self.reach_toggle = c(gui.add_checkbox(
            "Reach for the dragged target", False,
            hint="On: the arm shows its reach for the target instead of its learning moves. Run, Reset and "
                 "a new robot switch it off."))
        self.learn_toggle = c(gui.add_checkbox(
            "Learn while reaching", False, hint="Also take one learning step at each new target (inside the work space)."))
        self.target_input = c(gui.add_vector3(
            "Target x, y, z", start, step=0.01,
            hint="Type where the arm should reach (in the work space: "
                 f"x {ws.low[0]:g}..{ws.high[0]:g}, y {ws.low[1]:g}..{ws.high[1]:g}, z {ws.low[2]:g}..{ws.high[2]:g})."))
        self.trace_button = c(gui.add_button(
            "Trace the diagonal", icon=viser.Icon.LINE,
            hint="Fig. 11.10: move along the work space's diagonal with the learned map and report the "
                 "largest joint-angle jump."))
        self.reach_text = gui.add_markdown("")
        # A tab that may not act has no gizmo to drag (transform controls cannot be disabled in viser):
        # app/audience.py shows it to those that may. Drawn over everything (no depth test), so that no
        # camera's image plane nor the arm can hide it; its size fixed on the screen.
        self.drag = panel.audience.register_gizmo(panel.server.scene.add_transform_controls(
            "/drag", scale=GIZMO_PIXELS, fixed=True, disable_rotations=True, position=start, line_width=3.0,
            disable_axes=panel.view_only, disable_sliders=panel.view_only, depth_test=False))
        panel.server.scene.add_icosphere("/drag/ball", radius=0.012 * ws.length / BOOK_LENGTH, color=(230, 30, 40))
        panel.on_update(self.reach_toggle,
                        lambda e: None if self._quiet else self.reach_to(self.drag.position if e.target.value else None))
        panel.on_update(self.drag, lambda e: self._dragged(e.target.position, getattr(e, "phase", "update")))
        panel.on_update(self.target_input, lambda e: None if panel.syncing else self.reach_to(e.target.value))
        panel.on_click(self.trace_button, lambda _: panel.do(panel.session.trace_diagonal))

    @contextlib.contextmanager
    def _quietly(self):
        """Set the reach checkbox without its callback acting on the change."""
        self._quiet = True
        try:
            yield
        finally:
            self._quiet = False

    def _dragged(self, xyz, phase: str) -> Reach | None:
        """The gizmo moved: reach for where it is, held within the targets' limits; where it went
        beyond them, put it at that edge once the drag ends."""
        limits = reach_limits(self.panel.session.learner.config.workspace)
        held = np.clip(np.asarray(xyz, float), limits[:, 0], limits[:, 1])
        reach = self.reach_to(held, move_gizmo=phase == "end")
        return reach

    def reach_to(self, xyz, move_gizmo: bool = True) -> Reach | None:
        """Reach for xyz with the learned map (what dragging the target does); None stops reaching.
        A target the session refuses (beyond the limits) changes nothing, and the x, y, z inputs show
        the target in force again."""
        panel = self.panel
        if not panel.allowed():
            return None
        try:
            reach = panel.session.set_reach_target(xyz, learn=bool(self.learn_toggle.value))
        except ValueError as exc:
            panel.error = first_line(exc)
            self._show_target(self._in_force())
            return None
        panel.error = ""
        if xyz is not None:
            xyz = tuple(float(v) for v in xyz)
            if move_gizmo and not np.allclose(self.drag.position, xyz):
                self.drag.position = xyz  # when called from Python or typed, move the gizmo too
            self._show_target(xyz)
            if not self.reach_toggle.value:
                with self._quietly():  # switch reaching on without its callback reaching for the old spot
                    self.reach_toggle.value = True
        return reach

    def _in_force(self) -> tuple:
        """The target reached for now, or the gizmo's place when there is none."""
        target = self.panel.session.snapshot().reach_target
        return tuple(float(v) for v in (self.drag.position if target is None else target))

    def _show_target(self, xyz) -> None:
        """Show `xyz` in the x, y, z inputs without reaching again (a refused value a page has sent
        is the inputs' value until then, so the page is sent the target in force)."""
        if not np.allclose(self.target_input.value, xyz):
            with self.panel.showing_values():
                self.target_input.value = tuple(xyz)

    def stop_reaching(self) -> None:
        """Leave the reaching mode (Run, Reset, another robot or seed, a loaded map, a reload)."""
        if self.reach_toggle.value:
            with self._quietly():
                self.reach_toggle.value = False
        self.panel.session.set_reach_target(None)

    def show(self, snap) -> None:
        self.reach_text.content = reach_text(snap.reach) if self.reach_toggle.value else (
            "Not reaching: the arm shows its learning moves.")


def reach_text(reach: Reach | None) -> str:
    if reach is None:
        return "The target is not seen by both cameras: nothing to reach for."
    where = "inside the work space" if reach.inside_workspace else "**outside the work space** (the map was not trained there)"
    return (f"Winner node **{reach.winner}** · remaining distance {error_text(reach.errors[-1])} "
            f"(gross move {error_text(reach.errors[0])}) · target {where}")
