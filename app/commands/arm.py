"""Extend and Restore the last segment: the arm changes under the learner, which is not told.

What happens when Extend is pressed: the run in the learner process (if any) stops and hands its
state back (`Session._exclusive`), the world's arm gets its longer last segment, the plot marks the
step and the arm is redrawn (`_arm_changed`), the error is measured at once, and the run goes on.
"""

from __future__ import annotations


class ArmCommands:
    """Extend and Restore the arm's last segment (a part of `app.session.Session`)."""

    def extend(self) -> None:
        with self._exclusive():
            self.learner.extend_last_segment()
            self._arm_changed("extend")

    def restore(self) -> None:
        with self._exclusive():
            self.learner.restore_segment()
            self._arm_changed("restore")

    def _arm_changed(self, kind: str) -> None:
        self._changed(kind, self.learner.t)
        self._driver.evaluate()
