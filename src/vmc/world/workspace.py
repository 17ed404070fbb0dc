"""The work space: the axis-aligned box the targets are drawn from, and its size and edges."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..core.checks import ConfigError


# Corner index pairs (12, 2) of a box's edges, corners numbered as in WorkSpace.corners.
BOX_EDGE_PAIRS = np.array([(i, i | 1 << k) for i in range(8) for k in range(3) if not i >> k & 1])


@dataclasses.dataclass(frozen=True)
class WorkSpace:
    """An axis-aligned box of targets; targets are drawn uniformly from it."""

    low: tuple[float, float, float] = (0.1, -0.35, 0.0)
    high: tuple[float, float, float] = (0.5, 0.35, 0.23)

    def __post_init__(self):
        low = np.asarray(self.low, dtype=float)
        high = np.asarray(self.high, dtype=float)
        if low.shape != (3,) or high.shape != (3,) or not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
            raise ConfigError(f"work space low/high must be three finite numbers each, got {self.low}, {self.high}")
        if np.any(high <= low):
            raise ConfigError(f"work space high {tuple(high)} must exceed low {tuple(low)} in every axis")
        object.__setattr__(self, "low", tuple(float(x) for x in low))
        object.__setattr__(self, "high", tuple(float(x) for x in high))
        object.__setattr__(self, "_low", low)
        object.__setattr__(self, "_size", high - low)

    @property
    def size(self) -> np.ndarray:
        return self._size.copy()

    @property
    def length(self) -> float:
        """The box's longest edge (0.7 for the book's box): "1 % of the work space" is 0.01 of it."""
        return float(self.size.max())

    def sample(self, rng: np.random.Generator, n: int | tuple = 1) -> np.ndarray:
        shape = (n,) if isinstance(n, int) else tuple(n)
        return self._low + rng.random(shape + (3,)) * self._size

    def sample_each(self, rngs: list[np.random.Generator]) -> np.ndarray:
        """One target per generator, (len(rngs), 3); the same numbers as `sample(rng, 1)` each."""
        if len(rngs) == 1:
            return self._low + rngs[0].random((1, 3)) * self._size
        return self._low + np.stack([rng.random(3) for rng in rngs]) * self._size

    def contains(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points)
        return np.all((p >= self.low) & (p <= self.high), axis=-1)

    def corners(self) -> np.ndarray:
        """The 8 corners (8, 3); corner i has bit k set where it is at `high` in axis k."""
        lo, hi = np.asarray(self.low), np.asarray(self.high)
        return np.array([[(hi if (i >> k) & 1 else lo)[k] for k in range(3)] for i in range(8)])

    def edges(self) -> np.ndarray:
        """The 12 edges (12, 2, 3), each along one axis: a clean wireframe."""
        return self.corners()[BOX_EDGE_PAIRS]


# The book's box's longest edge (0.7): errors are quoted as a fraction of it, other scenes scale by it.
BOOK_LENGTH = WorkSpace().length
