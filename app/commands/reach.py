"""The Reach tab's commands: reach for a target with the learned map (and, if asked, learn there),
and "Trace the diagonal" (Fig. 11.10), which the snapshot then plays for TRACE_SECONDS.
"""

from __future__ import annotations

import time

import numpy as np

from vmc.experiments.paths import smoothness, trace_diagonal

from ..state import Reach

TRACE_SECONDS, TRACE_HOLD = 5.0, 3.0  # "Trace the diagonal": play the path, then hold its end
REACH_MARGIN = 0.1  # a target lies within the work space grown by this fraction of its length


def reach_limits(workspace) -> np.ndarray:
    """(3, 2) low and high of each axis a target may lie in: the work space grown by REACH_MARGIN of
    its length on every side (the map was trained in the box; a little outside shows how it fares)."""
    margin = REACH_MARGIN * workspace.length
    return np.stack([np.asarray(workspace.low, float) - margin, np.asarray(workspace.high, float) + margin], axis=1)


class ReachCommands:
    """Reaching for a target and tracing the diagonal (a part of `app.session.Session`)."""

    def set_reach_target(self, xyz, learn: bool = False) -> Reach | None:
        """Reach for `xyz` with the learned map; with `learn`, also take one learning step there.

        None clears the target (the arm shows the learning movements again).
        """
        with (self._exclusive() if learn else self._lock):
            if xyz is None:
                if self._reach_target is not None:
                    self._reach_target, self._reach_at = None, time.monotonic()
                return None
            x = np.asarray(xyz, dtype=float).reshape(3)
            if not np.all(np.isfinite(x)):
                raise ValueError(f"target must be three finite numbers, got {xyz!r}")
            limits = reach_limits(self.learner.config.workspace)
            if np.any(x < limits[:, 0]) or np.any(x > limits[:, 1]):
                box = ", ".join(f"{a} {lo:.3g}..{hi:.3g}" for a, (lo, hi) in zip("xyz", limits))
                raise ValueError(f"a target must lie within the work space grown by a tenth ({box}); "
                                 f"({', '.join(f'{v:.3g}' for v in x)}) is refused")
            if self._reach_target is None or not np.array_equal(self._reach_target, x):
                self._reach_at = time.monotonic()  # news for the message line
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
            self._message = (f"tracing the work space's diagonal ({points} targets, {TRACE_SECONDS:g} s): "
                             + smoothness(trace.thetas, trace.targets).line())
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
