"""Experiments: the learning curve of docs/model.md §5 and the learner states the book's figures show.

`run_curve` is the protocol behind Fig. 11.7: learn, and every `eval_every` steps measure the
positioning error on fresh targets with learning off; at the extension step measure just before
and just after the last segment is lengthened. It returns a `Curve` of arrays (one row per
evaluation, one column per seed) that writes itself as CSV and summarises itself as a table.

`figure_state` collects, for one network, what Fig. 11.4-11.6 draw: w_r, where the cameras see
the end effector at θ_r, and the Jacobian test tripods. Pictures are drawn in `vmc.experiments.plots`.
Ground truth (3-D positions) is used here for evaluation and pictures only, never for learning.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import os
import time
import warnings
from typing import Callable, Iterable, Sequence

import numpy as np

from ..core.checks import ExperimentError
from ..model.config import Config
from ..world.workspace import BOOK_LENGTH, BOX_EDGE_PAIRS
from ..model.evaluation import positioning_error
from ..model.lattice import lattice_edges
from ..model.learner import Learner
from .protocol import Driver, Plan

CSV_COLUMNS = ("step", "seed", "extended", "error_gross", "error_corr1", "error_corr2")
ERROR_NAMES = ("gross", "corr1", "corr2")

# The book's values (docs/model.md §6, Fig. 11.7), for reference lines: (step, error, label).
BOOK_VALUES = (
    (100, 0.035, "book: ≈5 % after 100 steps"),
    (6000, 0.0004, "book: ≈0.06 % after 6000 steps"),
    (7000, 0.007, "book: ≈1 % right after the extension"),
)


@dataclasses.dataclass
class Curve:
    """Positioning errors over learning, for K seeds.

    step (E,), extended (E,) bool: one entry per evaluation (the extension step appears twice,
    before and after lengthening); errors (E, K, 3): mean error after the gross move, after one
    and after two corrections; seeds (K,); extend_at the extension step or None.
    """

    step: np.ndarray
    extended: np.ndarray
    errors: np.ndarray
    seeds: tuple[int, ...]
    extend_at: int | None
    seconds: float = 0.0
    diverged_at: tuple[int, ...] | None = None  # per seed: step at which it diverged, -1 if never
    workspace_length: float = BOOK_LENGTH  # the work space's longest edge
    # Per seed, over the whole run: targets drawn again because a camera did not see them, and
    # learning steps with a move the cameras did not see (docs/model.md §3); None: not counted.
    redrawn: tuple[int, ...] | None = None
    unseen: tuple[int, ...] | None = None

    def rows(self) -> Iterable[tuple]:
        """(step, seed, extended, error_gross, error_corr1, error_corr2) per evaluation and seed."""
        for e in range(len(self.step)):
            for k, seed in enumerate(self.seeds):
                yield (int(self.step[e]), int(seed), int(self.extended[e]), *map(float, self.errors[e, k]))

    def write_csv(self, path: str | os.PathLike) -> None:
        with open(path, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(CSV_COLUMNS)
            for row in self.rows():
                writer.writerow(row[:3] + tuple(f"{x:.6g}" for x in row[3:]))

    @classmethod
    def read_csv(cls, path: str | os.PathLike) -> "Curve":
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        if not rows:
            raise ExperimentError(f"{path}: no rows")
        seeds = tuple(dict.fromkeys(int(r["seed"]) for r in rows))
        keys = list(dict.fromkeys((int(r["step"]), int(r["extended"])) for r in rows))
        index = {key: i for i, key in enumerate(keys)}
        errors = np.full((len(keys), len(seeds), 3), np.nan)
        for r in rows:
            e = index[(int(r["step"]), int(r["extended"]))]
            errors[e, seeds.index(int(r["seed"]))] = [float(r[f"error_{n}"]) for n in ERROR_NAMES]
        step = np.array([k[0] for k in keys])
        extended = np.array([bool(k[1]) for k in keys])
        jumps = step[1:][extended[1:] & ~extended[:-1]]
        return cls(step, extended, errors, seeds, int(jumps[0]) if len(jumps) else None)

    def at(self, step: int, extended: bool | None = None) -> np.ndarray | None:
        """Errors (K, 3) at `step` (the last such evaluation unless `extended` picks one)."""
        hits = np.flatnonzero((self.step == step) & (True if extended is None else self.extended == extended))
        return self.errors[hits[-1]] if len(hits) else None

    def key_points(self) -> list[tuple[str, np.ndarray]]:
        """(label, errors (K, 3)) at the steps the book quotes: 100, 6000, around the extension, final."""
        final = int(self.step[-1])
        points = [(f"{s}", self.at(s)) for s in (100, 6000)
                  if s < final and s != self.extend_at and self.at(s) is not None]
        if self.extend_at is not None:
            points.append((f"{self.extend_at} before ext.", self.at(self.extend_at, False)))
            points.append((f"{self.extend_at} after ext.", self.at(self.extend_at, True)))
        if final != self.extend_at:
            points.append((f"{final} (final)", self.errors[-1]))
        return points

    def _first_not_finite(self) -> dict[int, int]:
        """network k -> the first step at which one of its errors is NaN or infinite."""
        bad = ~np.isfinite(self.errors).all(axis=2)  # (E, K)
        return {k: int(self.step[np.flatnonzero(bad[:, k])[0]]) for k in range(bad.shape[1]) if bad[:, k].any()}

    def diverged(self) -> dict[int, int]:
        """seed -> the first step at which it diverged: its learning stopped (the learner's guard), or
        an error measured there is NaN or infinite (its figures from then on mean nothing)."""
        out = {}
        not_finite = self._first_not_finite()
        for k, seed in enumerate(self.seeds):
            steps = [not_finite[k]] if k in not_finite else []
            if self.diverged_at is not None and self.diverged_at[k] >= 0:
                steps.append(int(self.diverged_at[k]))
            if steps:
                out[int(seed)] = min(steps)
        return out

    def divergence(self) -> str | None:
        """One line naming the seeds that diverged and where (as vmc.DivergenceError does), or None."""
        diverged = self.diverged()
        if not diverged:
            return None
        return "learning diverged (" + ", ".join(f"seed {s} at step {t}" for s, t in diverged.items()) + ")"

    def summary(self) -> str:
        """A plain-text table: median [min, max] over seeds at the key steps (of the finite errors:
        a seed whose error is NaN or infinite is named below the table as diverged)."""
        header = f"{'step':>18}" + "".join(f"  {'error ' + n + ': median [min, max]':>29}" for n in ERROR_NAMES)
        length = self.workspace_length
        lines = [f"positioning error over {len(self.seeds)} seed(s) (length units; work space {length:.4g} long)",
                 header]
        with warnings.catch_warnings():  # all-NaN columns stay NaN in the table
            warnings.simplefilter("ignore", RuntimeWarning)
            for label, e in self.key_points():
                e = np.where(np.isfinite(e), e, np.nan)
                cells = "".join(f"  {np.nanmedian(e[:, j]):9.5f} [{np.nanmin(e[:, j]):8.5f}, {np.nanmax(e[:, j]):8.5f}]"
                                if np.isfinite(e[:, j]).any() else f"  {'diverged (not finite)':>29}" for j in range(3))
                lines.append(f"{label:>18}{cells}")
        if self.diverged_at is not None and max(self.diverged_at) >= 0:
            lines.append("diverged (stopped learning): " + ", ".join(
                f"seed {s} at step {d}" for s, d in zip(self.seeds, self.diverged_at) if d >= 0))
        not_finite = self._first_not_finite()
        if not_finite:
            lines.append("diverged (error not finite): " + ", ".join(
                f"seed {self.seeds[k]} from step {t}" for k, t in not_finite.items()) + "; the table leaves those values out")
        at6000 = self.at(6000, extended=False if self.extend_at == 6000 else None)
        if at6000 is not None:
            limit = 0.01 * length / BOOK_LENGTH  # 0.01 for the book's box, scaled with the work space
            ok = int(np.sum(at6000[:, 1] < limit))
            lines.append(f"converged (error after one correction < {limit:.3g} at step 6000): {ok} of {len(self.seeds)} seeds")
        lines += self.seeing()
        if self.seconds:
            lines.append(f"run time {self.seconds:.1f} s")
        return "\n".join(lines)

    def seeing(self) -> list[str]:
        """Lines on what the cameras did not see in learning (targets drawn again, moves unseen):
        shares per seed, median [min, max]; none where nothing was missed."""
        if self.redrawn is None or self.unseen is None or not (max(self.redrawn) or max(self.unseen)):
            return []
        steps = max(int(self.step.max()), 1)
        redrawn = 100 * np.array(self.redrawn) / (steps + np.array(self.redrawn))
        unseen = 100 * np.array(self.unseen) / steps

        def cell(x):
            return f"{np.median(x):.2f} % [{x.min():.2f}, {x.max():.2f}]"

        return [f"targets drawn again (a camera did not see them): {cell(redrawn)} of the targets shown",
                f"learning steps with a move the cameras did not see: {cell(unseen)} of {steps} steps"]


def evaluation_steps(steps: int, eval_every: int, extend_at: int | None) -> list[int]:
    """Steps at which the error is measured: 0, every `eval_every`, the extension step, the end."""
    return Plan.book(steps, extend_at, eval_every).evaluation_steps()


def run_curve(config: Config, steps: int = 10_000, extend_at: int | None = 7000, eval_every: int = 100,
              eval_targets: int = 1000, progress: Callable[[int, int], None] | None = None,
              learner: Learner | None = None) -> Curve:
    """Learn for `steps` steps with all seeds of `config` in lockstep and measure as docs/model.md §5.

    `extend_at` (None or 0: never) lengthens the last segment after that many steps, measuring
    just before and just after. `progress(t, steps)` is called after each stretch of learning.
    """
    if steps < 0:
        raise ExperimentError(f"steps must be >= 0, got {steps}")
    if eval_every < 1:
        raise ExperimentError(f"eval_every must be >= 1, got {eval_every}")
    if eval_targets < 1:
        raise ExperimentError(f"eval_targets must be >= 1, got {eval_targets}")
    if extend_at == 0:
        extend_at = None
    if extend_at is not None and not 0 < extend_at <= steps:
        raise ExperimentError(f"extension step {extend_at} lies outside the run (1..{steps})")
    started = time.perf_counter()
    learner = learner if learner is not None else Learner(config)
    out_step, out_ext, out_err = [], [], []

    def measure(learner):
        out_step.append(learner.t)
        out_ext.append(learner.extended)
        out_err.append(positioning_error(learner, eval_targets, corrections=2))

    Driver(learner, Plan.book(steps, extend_at, eval_every), evaluate=measure, progress=progress).run()
    return Curve(np.array(out_step), np.array(out_ext), np.array(out_err), tuple(learner.config.seeds),
                 extend_at, time.perf_counter() - started, _counts(learner, "diverged_at"),
                 learner.config.workspace.length, _counts(learner, "redrawn_count"), _counts(learner, "unseen_count"))


def _counts(learner, name: str) -> tuple[int, ...] | None:
    """Per network the learner's counter `name` (None where the learner has none)."""
    values = getattr(learner, name, None)
    return None if values is None else tuple(int(v) for v in values)


# --- the states Fig. 11.4-11.6 draw -------------------------------------------------------------


@dataclasses.dataclass
class FigureState:
    """What the book's figures show of one network after `t` learning steps (all in camera space).

    w (N, 4) the nodes; edges (E, 2) lattice neighbours; seen (N, 4) where the cameras see the end
    effector at θ_r; tripods (N, 3, 4) where they see it after the test moves along the box's x, y
    and z edges commanded through A_r; targets (N, 3, 4) where those test moves should have gone;
    box (12, 2, 4) the work-space box's edges as the cameras see them. Camera 1 is [..., :2],
    camera 2 [..., 2:].
    """

    t: int
    w: np.ndarray
    edges: np.ndarray
    seen: np.ndarray
    tripods: np.ndarray
    targets: np.ndarray
    box: np.ndarray
    delta: float


def box_edges(corners: np.ndarray) -> np.ndarray:
    """The 12 edges (12, 2, 3) of a box given by its 8 corners (numbered as in WorkSpace.corners)."""
    return np.asarray(corners)[BOX_EDGE_PAIRS]


def jacobian_test(arm, see, theta: np.ndarray, A: np.ndarray, delta: float = 0.03, ends: np.ndarray | None = None):
    """The test of Fig. 11.6, for every node: small moves along the box's edges commanded through A_r.

    From the end effector at θ_r, the wanted image move is the image of a 3-D move of `delta` along
    each axis; the command is θ_r + A_r Δu. `see` maps 3-D points to camera images (..., 4).
    Returns ends (N, 3) where θ_r puts the end effector, seen (N, 4) its image, targets (N, 3, 4)
    where the test moves should be seen and tripods (N, 3, 4) where they are. Ground truth (FK)
    is used: this is for pictures, never for learning. `ends` may pass arm.forward(theta) if known.
    """
    ends = arm.forward(theta) if ends is None else ends
    seen = see(ends)
    targets = see(ends[:, None, :] + delta * np.eye(3)[None])
    commanded = theta[:, None, :] + np.einsum("nli,nei->nel", A, targets - seen[:, None, :])
    return ends, seen, targets, see(arm.forward(commanded))


def figure_state(learner: Learner, network: int = 0, delta: float = 0.03) -> FigureState:
    """Collect the pictures' content for network `network` of `learner` (no learning)."""
    world = learner.world
    w = learner.w[network].copy()
    theta = learner.theta[network]
    A = learner.A[network]
    see = functools.partial(world.look, network=network, measure=True)  # pictures: learning off
    _, seen, targets, tripods = jacobian_test(world.arm, see, theta, A, delta)
    box = world.cameras.see(learner.config.workspace.edges())
    return FigureState(learner.t, w, lattice_edges(learner.config.lattice_shape), seen, tripods, targets,
                       box, delta)


def figure_states(config: Config, stages: Sequence[int] = (0, 2000, 6000), network: int = 0,
                  delta: float = 0.03, progress: Callable[[int, int], None] | None = None) -> list[FigureState]:
    """Train one learner and take a `figure_state` at each of the (increasing) `stages`."""
    stages = list(stages)
    if not stages or any(s < 0 for s in stages) or sorted(set(stages)) != stages:
        raise ExperimentError(f"stages must be increasing step counts >= 0, got {stages}")
    learner = Learner(config)
    if not 0 <= network < learner.K:
        raise ExperimentError(f"network {network} out of range (the learner holds {learner.K})")
    states = []
    Driver(learner, Plan(stages[-1], eval_every=None, evaluations=tuple(stages)), progress=progress,
           evaluate=lambda lrn: states.append(figure_state(lrn, network, delta))).run()
    return states
