"""The networks' initial state (docs/model.md §2): w_r over the targets' images, θ_r in poses the
cameras accept, A_r at random; and the camera-space metric the learner measures from the targets.

Everything here comes from what the cameras see: the images of presented targets and of the end
effector at random commanded poses. No 3-D position, segment length or camera pose enters.
"""

from __future__ import annotations

import numpy as np

from ..core.checks import ConfigError
from ..core.threads import per_network

_POSE_BLOCK = 256  # random poses per block in `sample_poses`


def initial_state(config, world, rngs) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """w (K, N, 4), θ (K, N, L), A (K, N, L, 4) and the metric (K, 4) of K networks, network k from
    generator rngs[k] alone (so the networks may be drawn in threads, vmc.core.threads)."""
    init, arm, N, L = config.init, world.arm, config.n_nodes, world.arm.n_joints
    low = np.where(np.isfinite(arm.lower), arm.lower, -np.pi)
    high = np.where(np.isfinite(arm.upper), arm.upper, np.pi)
    if init.theta_low is not None:
        low = np.asarray(init.theta_low, dtype=float)
    if init.theta_high is not None:
        high = np.asarray(init.theta_high, dtype=float)
    if low.shape != (L,) or high.shape != (L,) or np.any(high < low):
        raise ConfigError(f"init theta_low/theta_high must be {L} values with low <= high")
    if init.theta_low is None and init.theta_high is None and not arm.prismatic[0]:
        # "θ_r random, such that the end effector is in front of the robot": the base joint
        # faces the work space's half. With a one-way elbow this puts every node on one branch
        # (turned round by π, a bent-back arm reaches the same points on the other branch).
        low[0], high[0] = max(low[0], -np.pi / 2), min(high[0], np.pi / 2)
    K = len(rngs)
    w, theta, A, metric = np.empty((K, N, 4)), np.empty((K, N, L)), np.empty((K, N, L, 4)), np.empty((K, 4))

    def init_networks(ks: slice) -> None:
        for k in range(K)[ks]:
            rng = rngs[k]
            # What the cameras see of the work space: the images of presented targets.
            seen_targets = world.look(config.workspace.sample(rng, 2000), network=k)
            metric[k] = camera_metric(config.metric, seen_targets)
            box_lo, box_hi = image_box(seen_targets)
            w[k] = box_lo + rng.random((N, 4)) * (box_hi - box_lo)
            theta[k] = sample_poses(world, rng, low, high, seen_targets, init.kind, N, network=k)
            A[k] = rng.uniform(-init.a_scale, init.a_scale, (N, L, 4))

    per_network(K, K >= 2, init_networks)
    return w, theta, A, metric


def image_box(u_targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box in camera space (4,) of where presented targets were seen."""
    return np.nanmin(u_targets, axis=0), np.nanmax(u_targets, axis=0)


def camera_metric(kind: str, seen_targets: np.ndarray) -> np.ndarray:
    """Diagonal camera-space metric (4,): ones ("euclidean"), or each camera weighted by 1/spread²
    ("balanced").

    The spread is the RMS standard deviation of the presented targets' image coordinates in
    that camera, relative to camera 1, so camera 1 keeps weight 1 and distances stay in its units.
    """
    if kind == "euclidean":
        return np.ones(4)
    spread = np.sqrt(np.nanvar(seen_targets, axis=0).reshape(2, 2).mean(-1))
    return np.repeat((spread[0] / spread) ** 2, 2)


def sample_poses(world, rng, low, high, seen_targets, kind, n, batch=4096, tries=400, network=0) -> np.ndarray:
    """`n` random poses (n, L) within [low, high] that the cameras accept (those of network `network`).

    "workspace": the end effector is seen where targets are seen: its image lies within the
    typical target spacing of some presented target's image (two views pin down a 3-D point,
    so this means "inside the work space" without knowing where the cameras are).
    "book": the end effector is seen by both cameras at all.
    """
    L = len(low)
    targets = seen_targets[np.all(np.isfinite(seen_targets), axis=-1)]
    t2 = (targets * targets).sum(-1)
    if kind == "workspace":
        # Nearest-neighbour distances among the target images set the acceptance radius.
        nearest = np.empty(len(targets))
        for start in range(0, len(targets), _POSE_BLOCK):  # a block of rows at a time: in cache
            rows = slice(start, start + _POSE_BLOCK)
            d2 = t2[rows, None] - 2 * targets[rows] @ targets.T + t2[None, :]
            d2[np.arange(len(d2)), np.arange(start, start + len(d2))] = np.inf
            nearest[rows] = d2.min(axis=1)
        radius2 = np.quantile(nearest, 0.9)
    found, count = [], 0
    for _ in range(tries):
        poses = low + rng.random((batch, L)) * (high - low)
        # Tested a block at a time, up to the block that completes the n: the distances to
        # all target images cost most of a learner's construction (a row's test does not
        # depend on the others, and the generator has drawn the whole batch all the same).
        for start in range(0, batch, _POSE_BLOCK):
            th = poses[start:start + _POSE_BLOCK]
            v = world.move(th, network=network)
            ok = np.all(np.isfinite(v), axis=-1)
            if kind == "workspace":
                vv = np.where(ok[:, None], v, 0.0)
                near = ((vv * vv).sum(-1)[:, None] - 2 * vv @ targets.T + t2[None, :]).min(axis=1)
                ok &= near <= radius2
            found.append(th[ok])
            count += int(ok.sum())
            if count >= n:
                return np.concatenate(found)[:n]
    raise ConfigError(
        f"init: in {tries * batch} random poses the cameras saw the end effector inside the work "
        f"space only {count} times (need {n}); can the arm reach the work space?"
    )
