"""Extend and Restore the last segment: the arm changes under the learner, which is not told.

What happens when Extend is pressed: the run in the learner process (if any) stops and hands its
state back (`Session._exclusive`), the world's arm gets its longer last segment (by the network's
configured extension: the book's 0.05 for the book's arm, the same share of the reach for a robot
in an automatic scene), the plot marks the step and the arm is redrawn (`_arm_changed`), the error
is measured at once, the run goes on, and the message line says what changed and by how much.
"""

from __future__ import annotations

from ..words import error_text


class ArmCommands:
    """Extend and Restore the arm's last segment (a part of `app.session.Session`)."""

    def extend(self) -> None:
        with self._exclusive():
            if self.learner.extended:
                self._message = "the last segment is extended already (Restore gives it its length back)"
                return
            self.learner.extend_last_segment()
            if not self._arm_changed("extend"):
                return  # the measurement right after it stopped learning, and says why
            world = self.learner.world
            d = world.arm.extension - world.base_arm.extension
            share = 100 * d / self._arm_reach
            self._message = (f"last segment extended by {d:.3g} ({share:.1f} % of the arm's reach) at step "
                             f"{self.learner.t}: the learner is not told{self._then()}")

    def restore(self) -> None:
        with self._exclusive():
            if not self.learner.extended:
                self._message = "the last segment has its own length already"
                return
            self.learner.restore_segment()
            if not self._arm_changed("restore"):
                return
            self._message = f"last segment restored to its length at step {self.learner.t}{self._then()}"

    def _arm_changed(self, kind: str) -> bool:
        """Mark the change and measure at once; False if the measurement stopped learning (not finite)."""
        self._changed(kind, self.learner.t)
        self._driver.evaluate()
        return self._driver.error is None

    def _then(self) -> str:
        """What the change did to the error at once, and what to press to watch the learner adapt."""
        latest = self.history.latest()
        error = "" if latest is None else f"; error now {error_text(latest[1])} after 1 correction"
        return error + ("" if self._running else " (Run to watch it re-learn)")
