"""The Fig. 11.10 test: the end effector commanded along the diagonal of the work space.

`trace_diagonal` asks a trained network for the joint angles at evenly spaced targets on the
work space's diagonal (gross move plus corrections, no learning) and `smoothness` measures how
the chosen angles vary along the path: the largest joint-angle jump between consecutive path
points against the typical one. `plot_stroboscope` draws the arm at the path points, one picture
over another, as in the book. `path_test` trains a learner and does all three for every seed.

Ground truth (3-D targets, the arm's pose) is used here for the targets' images, the errors and
the pictures only; the joint angles come from the learned maps alone.
"""

from __future__ import annotations

import dataclasses
import functools
import os

import numpy as np

from ..model.config import Config
from ..model.learner import Learner
from .protocol import Driver, Plan


@dataclasses.dataclass
class PathTrace:
    """One network's movement along a path of M targets.

    targets (M, 3); thetas (M, L) the commanded joint angles after `corrections` corrective moves;
    positions (M, 3) where the end effector went; errors (M,) their distance to the targets;
    winners (M,) the winning node for each target.
    """

    targets: np.ndarray
    thetas: np.ndarray
    positions: np.ndarray
    errors: np.ndarray
    winners: np.ndarray
    corrections: int


@dataclasses.dataclass(frozen=True)
class Smoothness:
    """How smoothly joint angles vary along a path (angles in radians, lengths in length units).

    jumps (M - 1,): the largest single-joint change |θ_{i+1} - θ_i|_∞ between consecutive points;
    max_jump, median_jump: their maximum and median; ratio = max_jump / median_jump ("a few" means
    a smooth path; a branch flip or a null-space jump shows as a ratio of tens); path_step the mean
    distance between consecutive targets; worst the index i of the largest jump (between i, i + 1).
    """

    jumps: np.ndarray
    max_jump: float
    median_jump: float
    ratio: float
    path_step: float
    worst: int

    def line(self) -> str:
        return (f"largest joint-angle jump {self.max_jump:.4f} rad (between points {self.worst} and "
                f"{self.worst + 1}), median {self.median_jump:.4f} rad, ratio {self.ratio:.2f}; "
                f"path step {self.path_step:.4f}")


def diagonal(workspace, n: int = 50) -> np.ndarray:
    """n evenly spaced targets (n, 3) on the work space's main diagonal, from its low to its high corner."""
    if n < 2:
        raise ValueError(f"a path needs at least 2 points, got {n}")
    low, high = np.asarray(workspace.low), np.asarray(workspace.high)
    return low + np.linspace(0.0, 1.0, n)[:, None] * (high - low)


def trace_path(learner: Learner, targets: np.ndarray, network: int = 0, corrections: int = 1) -> PathTrace:
    """Joint angles network `network` commands for each target (M, 3), without learning."""
    targets = np.asarray(targets, dtype=float)
    if targets.ndim != 2 or targets.shape[1] != 3:
        raise ValueError(f"targets must have shape (M, 3), got {targets.shape}")
    if not 0 <= network < learner.K:
        raise ValueError(f"network {network} out of range (the learner holds {learner.K})")
    u = learner.world.look(targets, network=network, measure=True)
    k = slice(network, network + 1)
    from ..model.learner import position

    p = position(learner.w[k], learner.theta[k], learner.A[k], u[None],
                 functools.partial(learner.world.move, network=network, measure=True), corrections,
                 learner.metric[k])
    thetas = p.thetas[-1, 0]
    positions = learner.world.arm.forward(thetas)
    return PathTrace(targets, thetas, positions, np.linalg.norm(positions - targets, axis=-1),
                     p.winner[0], corrections)


def trace_diagonal(learner: Learner, n: int = 50, network: int = 0, corrections: int = 1) -> PathTrace:
    """`trace_path` along the work space's diagonal: what "Trace the diagonal" shows."""
    return trace_path(learner, diagonal(learner.config.workspace, n), network, corrections)


def smoothness(thetas: np.ndarray, targets: np.ndarray | None = None) -> Smoothness:
    """The jumps of joint angles (M, L) along a path; `targets` (M, 3) give the path step."""
    thetas = np.asarray(thetas, dtype=float)
    if thetas.ndim != 2 or len(thetas) < 2:
        raise ValueError(f"thetas must have shape (M >= 2, L), got {thetas.shape}")
    jumps = np.abs(np.diff(thetas, axis=0)).max(axis=1)
    median = float(np.median(jumps))
    path_step = float(np.linalg.norm(np.diff(targets, axis=0), axis=1).mean()) if targets is not None else float("nan")
    worst = int(np.argmax(jumps))
    return Smoothness(jumps, float(jumps[worst]), median,
                      float(jumps[worst] / median) if median > 0 else float("inf"), path_step, worst)


def plot_stroboscope(learner: Learner, trace: PathTrace, path: str | os.PathLike, every: int = 1,
                     title: str | None = None) -> None:
    """Draw the arm at every `every`-th path point over one another (Fig. 11.10): 3-D and in the arm's plane."""
    from .plots import _pyplot

    plt, _ = _pyplot()

    arm = learner.world.arm
    shown = trace.thetas[::every]
    frames = arm.frames(shown)  # (P, L + 1, 4, 4)
    joints = np.concatenate([np.zeros((len(shown), 1, 3)), frames[:, :, :3, 3]], axis=1)  # base, joints, tip
    fig = plt.figure(figsize=(11, 5.2), layout="constrained")
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    colours = plt.get_cmap("viridis")(np.linspace(0, 1, len(shown)))
    for edge in learner.config.workspace.edges():
        ax3.plot(*edge.T, color="0.6", lw=0.7)
    for pts, c in zip(joints, colours):
        ax3.plot(*pts.T, color=c, lw=1.2, alpha=0.8)
    ax3.plot(*trace.targets[[0, -1]].T, color="tab:red", ls="--", lw=1)
    ax3.plot(*trace.positions.T, color="tab:red", lw=1.5)
    ax3.set_xlabel("x"), ax3.set_ylabel("y"), ax3.set_zlabel("z")
    ax3.set_box_aspect(np.ptp(np.concatenate([joints.reshape(-1, 3), learner.config.workspace.corners()]), axis=0) + 1e-9)
    ax3.set_title("the arm along the diagonal (colour: position on the path)", fontsize=9)
    # Side view in each pose's own vertical plane (distance from the base axis, height): the
    # posture the learned map chose, drawn one over another like the book's stroboscope.
    radial = np.hypot(joints[..., 0], joints[..., 1])
    for r, pts, c in zip(radial, joints, colours):
        ax2.plot(r, pts[:, 2], color=c, lw=1.0, alpha=0.8)
        ax2.plot(r[-1:], pts[-1:, 2], "o", color=c, ms=2)
    low, high = np.asarray(learner.config.workspace.low), np.asarray(learner.config.workspace.high)
    ax2.axhspan(low[2], high[2], color="0.92", zorder=0)
    ax2.set_aspect("equal")
    ax2.set_xlabel("distance from the base axis"), ax2.set_ylabel("z")
    ax2.set_title("each pose in its own vertical plane (grey: the work space's heights)", fontsize=9)
    s = smoothness(trace.thetas, trace.targets)
    fig.suptitle(title or f"{arm.name}: {learner.t} learning steps, {trace.corrections} correction(s); "
                 f"largest jump {s.max_jump:.3f} rad = {s.ratio:.1f}× the median", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


@dataclasses.dataclass
class PathReport:
    """`path_test` results: one trace and smoothness per seed, and the PNG written (if any)."""

    arm: str
    steps: int
    seeds: tuple[int, ...]
    traces: list[PathTrace]
    smoothness: list[Smoothness]
    picture: str | None

    def summary(self) -> str:
        lines = [f"{self.arm}, {self.steps} learning steps, diagonal of {len(self.traces[0].targets)} points "
                 f"(path step {self.smoothness[0].path_step:.4f}):"]
        for seed, tr, s in zip(self.seeds, self.traces, self.smoothness):
            lines.append(f"  seed {seed}: mean error {tr.errors.mean():.5f}; {s.line()}")
        ratios = np.array([s.ratio for s in self.smoothness])
        lines.append(f"  ratio largest/median jump over seeds: median {np.median(ratios):.2f}, max {ratios.max():.2f}")
        if self.picture:
            lines.append(f"  picture: {self.picture}")
        return "\n".join(lines)


def path_test(config: Config, steps: int = 6000, n_points: int = 50, corrections: int = 1,
              out: str | os.PathLike | None = None, network: int = 0, learner: Learner | None = None) -> PathReport:
    """Train `config` for `steps` steps (all seeds in lockstep), trace the diagonal with every network.

    With `out` (a directory) the stroboscopic picture of network `network` goes to
    out/path_<arm>.png.
    """
    learner = learner if learner is not None else Learner(config)
    Driver(learner, Plan(max(steps, learner.t), eval_every=None)).run()
    traces = [trace_diagonal(learner, n_points, k, corrections) for k in range(learner.K)]
    smooth = [smoothness(tr.thetas, tr.targets) for tr in traces]
    picture = None
    if out is not None:
        os.makedirs(out, exist_ok=True)
        picture = os.path.join(os.fspath(out), f"path_{learner.world.arm.name}.png")
        plot_stroboscope(learner, traces[network], picture)
    return PathReport(learner.world.arm.name, learner.t, tuple(learner.config.seeds), traces, smooth, picture)
