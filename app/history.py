"""The positioning-error curve of the running learner, bounded in length for the live plot."""

from __future__ import annotations

import numpy as np

from .words import error_text

COLUMNS = ("step", "after the gross move", "after 1 correction", "after 2 corrections")


class ErrorHistory:
    """(step, error after the gross move, after 1 and after 2 corrections) points and the steps of
    the world's changes (marks).

    Holds at most `max_points`; when full, every other point of the older half is dropped, so a
    long run keeps its whole shape at a coarser resolution and each plot update stays small.
    """

    def __init__(self, max_points: int = 1500):
        self.max_points = max_points
        self._rows: list[tuple[float, float, float, float]] = []
        self.marks: list[tuple[int, str]] = []

    def add(self, step: int, gross: float, corrected: float, twice: float = float("nan")) -> None:
        self._rows.append((float(step), gross, corrected, twice))
        if len(self._rows) > self.max_points:
            half = len(self._rows) // 2
            self._rows = self._rows[:half:2] + self._rows[half:]

    def mark(self, step: int, kind: str) -> None:
        self.marks.append((int(step), kind))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        rows = np.array(self._rows, dtype=float).reshape(-1, 4)
        return rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3]

    def latest(self) -> tuple[float, float, float] | None:
        """(gross, 1 correction, 2 corrections) of the last point, or None."""
        return self._rows[-1][1:] if self._rows else None

    def at(self, step: int) -> tuple[float, float, float] | None:
        """The last point recorded at `step` before any arm change there (None if none)."""
        rows = [r for r in self._rows if r[0] == step]
        return rows[0][1:] if rows else None

    def summary(self, steps) -> str:
        """The errors at `steps` in words (the book run's end): after 1 and after 2 corrections."""
        parts = []
        for step in steps:
            value = self.at(step)
            if value is not None:
                parts.append(f"{error_text(value[1])} / {error_text(value[2])} at {step}")
        return "error after 1 / 2 corrections " + ", ".join(parts) if parts else "no evaluations"
