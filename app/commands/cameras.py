"""Nudge camera 2 and Restore cameras: a camera moves in the learner's world without telling it
(the learner sees only the new images and must re-learn).
"""

from __future__ import annotations


class CameraCommands:
    """Moving a camera and putting the cameras back (a part of `app.session.Session`)."""

    def shift_camera(self, index: int = 1, dx: float = 0.0, dy: float = 0.0, dz: float = 0.0,
                     yaw_deg: float = 0.0, pitch_deg: float = 0.0) -> None:
        """Nudge camera `index` (0 or 1) in the learner's world; the learner is never told.

        Refused (ValueError, one line; nothing changes) for non-finite values, a move longer than
        the work space, a turn of more than 30°, or a pose that loses sight of the box (World.shift_camera).
        """
        values = (dx, dy, dz, yaw_deg, pitch_deg)
        with self._exclusive():
            self.learner.world.shift_camera(index, *values)  # refuses too large a nudge, in one line
            self._camera_changed(f"camera {index + 1} moved by ({dx:g}, {dy:g}, {dz:g}), turned {yaw_deg:g}° yaw, "
                                 f"{pitch_deg:g}° pitch: the learner is not told")

    def restore_cameras(self) -> None:
        with self._exclusive():
            world = self.learner.world
            if not world.cameras_moved:
                self._message = "the cameras are where they were"
                return
            world.restore_cameras()
            self._camera_changed("cameras restored")

    def _camera_changed(self, message: str) -> None:
        self._changed("shift", self.learner.t)
        self._message = message
        self._driver.evaluate()
