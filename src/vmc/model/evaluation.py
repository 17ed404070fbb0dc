"""Measuring the positioning error (docs/model.md §5): fresh targets, learning off, mean 3-D distance."""

from __future__ import annotations

import numpy as np

from .learner import Learner, compiled_kernel, position


def positioning_error(learner: Learner, n_targets: int = 1000, corrections: int = 2,
                      targets: np.ndarray | None = None) -> np.ndarray:
    """Mean distance end effector - target after the gross move and after each correction.

    Draws `n_targets` fresh targets per network from the network's evaluation generator (which
    the training stream never touches), unless `targets` (K, M, 3) or (M, 3) are given.
    Returns (K, corrections + 1): column 0 after the gross move, column j after j corrections.
    Ground truth (the 3-D targets and the arm's true pose) is used here, and only here.
    """
    if targets is None:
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

    def move(theta):
        p = world.arm.forward(theta)
        ends.append(p)
        return world.look(p, measure=True)  # what World.move returns, without computing the arm twice

    position(learner.w, learner.theta, learner.A, world.look(targets, measure=True), move, corrections,
             learner.metric)
    ends = np.stack(ends)
    dist = np.linalg.norm(ends - targets[None], axis=-1)
    return dist.mean(axis=-1).T
