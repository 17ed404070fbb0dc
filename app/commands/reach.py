"""The Reach tab's commands: reach for a target with the learned map (and, if asked, learn there),
and "Trace the diagonal" (Fig. 11.10), which the snapshot then plays for TRACE_SECONDS.
"""

from __future__ import annotations

import time

import numpy as np

from vmc.experiments.paths import smoothness, trace_diagonal

from ..state import Reach

TRACE_SECONDS, TRACE_HOLD = 5.0, 3.0  # "Trace the diagonal": play the path, then hold its end


class ReachCommands:
    """Reaching for a target and tracing the diagonal (a part of `app.session.Session`)."""

    def set_reach_target(self, xyz, learn: bool = False) -> Reach | None:
        """Reach for `xyz` with the learned map; with `learn`, also take one learning step there.

        None clears the target (the arm shows the learning movements again).
        """
        with (self._exclusive() if learn else self._lock):
            if xyz is None:
                self._reach_target = None
                return None
            x = np.asarray(xyz, dtype=float).reshape(3)
            if not np.all(np.isfinite(x)):
                raise ValueError(f"target must be three finite numbers, got {xyz!r}")
            self._reach_target = x
            if learn and self.learner.config.workspace.contains(x):
                self._driver.learn_at(x)
                self._after_steps()
            return self._reach()

    def trace_diagonal(self, points: int = 50) -> str:
        """Move along the work space's diagonal with the learned map (Fig. 11.10), no learning.

        The arm is then shown stepping along the path for TRACE_SECONDS; returns the smoothness line.
        """
        with self._lock:
            trace = trace_diagonal(self.learner, n=points)
            self._trace = (trace, time.monotonic())
            self._message = "diagonal: " + smoothness(trace.thetas, trace.targets).line()
            return self._message

    def _tracing(self):
        """(trace, index of the point shown) while a traced path plays, else None (lock held)."""
        if self._trace is None:
            return None
        trace, started = self._trace
        elapsed = time.monotonic() - started
        if elapsed > TRACE_SECONDS + TRACE_HOLD:
            self._trace = None
            return None
        i = min(len(trace.thetas) - 1, int(elapsed / TRACE_SECONDS * len(trace.thetas)))
        return trace, i

    def _reach(self) -> Reach | None:
        x = self._reach_target
        world = self.learner.world
        try:
            r = self.learner.reach(x, corrections=1)
        except ValueError:  # not seen by both cameras
            return None
        return Reach(x.copy(), r["winner"], r["thetas"], r["positions"], r["errors"],
                     r["inside_workspace"], world.look(x[None], 0, True)[0], world.look(r["positions"], 0, True))
