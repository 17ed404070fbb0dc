"""Measuring the positioning error (docs/model.md §5): fresh targets, learning off, mean 3-D distance."""

from __future__ import annotations

import numpy as np

from .guards import REDRAW_LIMIT
from .learner import Learner, compiled_kernel, position


def positioning_error(learner: Learner, n_targets: int = 1000, corrections: int = 2,
                      targets: np.ndarray | None = None) -> np.ndarray:
    """Mean distance end effector - target after the gross move and after each correction.

    Draws `n_targets` fresh targets per network from the network's evaluation generator (which
    the training stream never touches), unless `targets` (K, M, 3) or (M, 3) are given.
    Returns (K, corrections + 1): column 0 after the gross move, column j after j corrections.
    Ground truth (the 3-D targets and the arm's true pose) is used here, and only here.

    Rendered cameras (vmc.world.rendered) see the targets with each network's arm standing where
    its learning left it; a drawn target they do not see is drawn again from the evaluation
    generator, as in learning (given targets that are not seen are left out of the mean). The
    moves are seen in pictures too: a move the cameras do not see is not corrected.
    """
    drawn = targets is None
    if drawn:
        if n_targets < 1:
            raise ValueError(f"n_targets must be >= 1, got {n_targets}")
        targets = np.stack([learner.config.workspace.sample(rng, n_targets) for rng in learner.eval_rngs])
    targets = np.asarray(targets, dtype=float)
    if targets.ndim == 2:
        targets = np.broadcast_to(targets, (learner.K,) + targets.shape)
    if corrections >= 0 and learner._world_kernel_reason() is None:  # compiled (vmc.model.kernel), all networks in one call
        return compiled_kernel().errors(learner, targets, corrections)
    world = learner.world
    ends = []  # where the end effector really was after each move, (K, M, 3) each
    pictures = getattr(world, "rendered", None) is not None

    def move(theta):
        p = world.arm.forward(theta)
        ends.append(p)
        return world.move(theta, measure=True) if pictures else world.look(p, measure=True)  # (World.move, the arm once)

    if pictures:
        targets, u = seen_targets(learner, np.array(targets), drawn)
    else:
        u = world.look(targets, measure=True)
    position(learner.w, learner.theta, learner.A, u, move, corrections, learner.metric)
    dist = np.linalg.norm(np.stack(ends) - targets[None], axis=-1)
    if pictures:
        dist = np.where(np.isfinite(u).all(-1)[None], dist, np.nan)
        with np.errstate(invalid="ignore"):
            return np.nanmean(dist, axis=-1).T
    return dist.mean(axis=-1).T


def seen_targets(learner: Learner, targets: np.ndarray, redraw: bool) -> tuple[np.ndarray, np.ndarray]:
    """Targets (K, M, 3) and where the cameras see them (K, M, 4), each network's arm standing at its
    pose; with `redraw`, targets not seen are drawn again from the network's evaluation generator."""
    world, pose = learner.world, learner.pose
    u = world.look(targets, measure=True, pose=pose)
    for _ in range(REDRAW_LIMIT if redraw else 0):
        unseen = ~np.isfinite(u).all(-1)
        if not unseen.any():
            break
        for k in np.flatnonzero(unseen.any(-1)):  # network by network: each its own generators
            m = np.flatnonzero(unseen[k])
            targets[k, m] = learner.config.workspace.sample(learner.eval_rngs[k], len(m))
            u[k, m] = world.look(targets[k, m], network=int(k), measure=True, pose=pose[k])
    return targets, u
