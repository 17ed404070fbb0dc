"""The Reach tab: the arm reaches for a target with the learned map (a gross move, then one correction).

The target is a gizmo dragged in the 3-D scene or three numbers typed in; "Reach for the dragged
target" switches between the reach and the learning moves; "Learn while reaching" also takes one
learning step at each new target; "Trace the diagonal" plays Fig. 11.10. Dragging, typing and the
checkbox are kept in agreement without reaching twice (`reach_to`).
"""

from __future__ import annotations

import contextlib

import numpy as np
import viser

from vmc.world.workspace import BOOK_LENGTH

from ..state import Reach
from .top import error_text

DRAG_START = (0.3, 0.0, 0.12)
REACH_MARGIN = 0.1  # the gizmo stays within the work space grown by this fraction of its size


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
        lim = REACH_MARGIN * ws.length
        # A view-only page has no gizmo to drag (transform controls cannot be disabled in viser).
        # Drawn over everything (no depth test) and kept near the work space, so that no camera's
        # image plane can hide it or take it out of reach.
        self.drag = panel.server.scene.add_transform_controls(
            "/drag", scale=0.12 * ws.length / BOOK_LENGTH, disable_rotations=True, position=start, line_width=2.0,
            visible=not panel.view_only, disable_axes=panel.view_only, disable_sliders=panel.view_only,
            depth_test=False, translation_limits=tuple((lo - lim, hi + lim) for lo, hi in zip(ws.low, ws.high)))
        panel.server.scene.add_icosphere("/drag/ball", radius=0.01 * ws.length / BOOK_LENGTH, color=(230, 30, 40))
        panel.on_update(self.reach_toggle,
                        lambda e: None if self._quiet else self.reach_to(self.drag.position if e.target.value else None))
        panel.on_update(self.drag, lambda e: self.reach_to(e.target.position))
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

    def reach_to(self, xyz) -> Reach | None:
        """Reach for xyz with the learned map (what dragging the target does); None stops reaching."""
        panel = self.panel
        if not panel.allowed():
            return None
        if xyz is not None and not np.allclose(self.drag.position, xyz):
            self.drag.position = tuple(float(v) for v in xyz)  # when called from Python, move the gizmo too
        if xyz is not None and not np.allclose(self.target_input.value, xyz):
            with panel.showing_values():  # show a dragged target in the x, y, z inputs without reaching twice
                self.target_input.value = tuple(float(v) for v in xyz)
        if xyz is not None and not self.reach_toggle.value:
            with self._quietly():  # switch reaching on without its callback reaching for the old spot
                self.reach_toggle.value = True
        return panel.do(panel.session.set_reach_target, xyz, learn=bool(self.learn_toggle.value))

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
