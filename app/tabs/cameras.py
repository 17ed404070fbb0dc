"""The Cameras tab: what the two cameras see, and a camera moved without telling the learner.

The camera pictures (the lattice as each camera sees it, Figs. 11.5 and 11.6 by checkbox), the
scene's shadows, and the "Nudge camera 2" folder: a move and a turn, then Restore cameras.
"""

from __future__ import annotations

import time

import numpy as np
import viser

from vmc.world.world import NUDGE_MAX_DEG

from ..picture import picture_size, render

PICTURE_PERIOD = 0.5  # s between panel picture updates (the 3-D views update at the push rate; the
# pictures cost ~12 ms each time, so 2 Hz keeps the app under a fifth of a core)
NUDGE_START = ((0.02, 0.0, 0.0), (2.0, 0.0))  # (dx, dy, dz), (yaw°, pitch°)


class CamerasTab:
    """The camera pictures and what they draw, the shadows, and the camera nudge."""

    def __init__(self, panel, gui, shadows: bool):
        self.panel = panel
        self._picture_time = 0.0
        self._picture_key = None
        c = panel.control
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
        panel.on_update(self.shadows, lambda e: self._set_shadows(e.target.value))
        self.pictures = [gui.add_image(np.zeros(picture_size(f)[::-1] + (3,), np.uint8), label=f"camera {i + 1}",
                                       format="jpeg", jpeg_quality=90)
                         for i, f in enumerate(panel.frames)]
        shift, turn = NUDGE_START
        # A nudge moves a camera by at most the work space's size and turns it by at most
        # NUDGE_MAX_DEG (World.shift_camera): values beyond are refused as they are typed (app/guard.py).
        self._reach = panel.session.snapshot().workspace.length
        with gui.add_folder("Nudge camera 2"):
            self.nudge_shift = c(gui.add_vector3(
                "Move dx, dy, dz", shift, min=(-self._reach,) * 3, max=(self._reach,) * 3, step=0.005,
                hint="How far a nudge moves camera 2, in length units (at most the work space's size)."))
            self.nudge_turn = c(gui.add_vector2(
                "Turn yaw°, pitch°", turn, min=(-NUDGE_MAX_DEG,) * 2, max=(NUDGE_MAX_DEG,) * 2, step=0.5,
                hint=f"How far a nudge turns camera 2, in degrees (at most {NUDGE_MAX_DEG:g})."))
            self.nudge_button = c(gui.add_button(
                "Nudge camera 2", icon=viser.Icon.CAMERA,
                hint="Move camera 2 without telling the learner: its error rises and it re-learns. "
                     "The old pose stays drawn faintly."))
            self.restore_cameras_button = c(gui.add_button(
                "Restore cameras", icon=viser.Icon.CAMERA_OFF, hint="Put the cameras back where they were."))
        panel.on_click(self.nudge_button, lambda _: self.nudge())
        panel.on_click(self.restore_cameras_button, lambda _: panel.do(panel.session.restore_cameras))

    def _set_shadows(self, on: bool) -> None:
        self.panel.server.scene.configure_default_lights(True, cast_shadow=bool(on))

    def nudge(self):
        """Move camera 2 by the panel's (dx, dy, dz) and turn it by (yaw°, pitch°)."""
        values = tuple(self.nudge_shift.value) + tuple(self.nudge_turn.value)
        return self.panel.do(self.panel.session.shift_camera, 1, *values)

    def show(self, snap) -> None:
        self.restore_cameras_button.disabled = not snap.cameras_moved or self.panel.view_only
        if snap.workspace.length != self._reach:  # another robot's scene: its own size
            self._reach = snap.workspace.length
            self.nudge_shift.min, self.nudge_shift.max = (-self._reach,) * 3, (self._reach,) * 3

    def show_pictures(self, snap, drawings) -> None:
        """Redraw the camera pictures when what they show changed, at most every PICTURE_PERIOD."""
        frames = self.panel.frames
        key = (snap.t, snap.generation, snap.arm_version, self.show_crosses.value, self.show_tripods.value,
               None if snap.reach is None else tuple(snap.reach.target), snap.cameras, frames)
        now = time.monotonic()
        if key != self._picture_key and now - self._picture_time >= PICTURE_PERIOD:
            self._picture_key, self._picture_time = key, now
            for i, (handle, drawing, frame) in enumerate(zip(self.pictures, drawings, frames)):
                handle.image = render(drawing, frame, f"camera {i + 1}: lattice at t = {snap.t}")
