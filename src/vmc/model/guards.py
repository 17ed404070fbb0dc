"""The guards of the learning rule: what the cameras cannot teach, or what diverged, is kept out.

A target a camera does not see is drawn again (`redrawn`; rendered cameras: the arm may hide it).
Step 7's δ2 = 1/|Δv|² needs |Δv| away from 0; a move the cameras did not see (NaN in the images)
teaches only what does not need it: the input map learns from the target, θ_r from the gross
move if that was seen (θ* needs only v_i), A_r nothing (A* needs Δv). An estimate that is
non-finite or beyond all plausible size means the network diverged, and a diverged network
learns nothing from then on. The trust region bounds step 7's joint-space step (vmc's departure
from the book, docs/model.md §7). The compiled kernel (vmc.model.kernel) applies the same guards
with the same limits.
"""

from __future__ import annotations

import numpy as np

# A network has diverged when an estimate of step 7 is non-finite or beyond these bounds (learned
# A entries are ~10², joint angles a few radians).
A_LIMIT = 1e9
THETA_LIMIT = 1e6
# A target not seen by both cameras is drawn again, at most this many times in one step (then the
# network skips the step): with the arm hiding a tenth of the work space, 20 misses in a row
# happen once in 10^20 steps.
REDRAW_LIMIT = 20


def redrawn(learner, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Training targets x (K, 3) and their images u (K, 4), each target a camera did not see drawn
    again from its network's own generator (counted in learner.redrawn_count), up to REDRAW_LIMIT
    times; where none was seen u stays NaN. The arm stands at learner.pose while the cameras look."""
    world, pose = learner.world, learner.pose
    u = world.look(x, pose=pose)
    unseen = ~np.isfinite(u).all(-1)
    for _ in range(REDRAW_LIMIT):
        if not unseen.any():
            break
        for k in np.flatnonzero(unseen):  # network by network: each its own generators (targets, noise)
            x[k] = learner.config.workspace.sample_each([learner.train_rngs[k]])[0]
            u[k] = world.look(x[k:k + 1], network=int(k), pose=pose[k:k + 1])[0]
            learner.redrawn_count[k] += 1
            unseen[k] = not np.isfinite(u[k]).all()
    return x, u


def dv2_floor(min_delta_v: float) -> float:
    """The smallest |Δv|² δ2 may divide by."""
    return max(min_delta_v ** 2, 1e-300)


def delta_v_ok(dv2: np.ndarray, min_delta_v: float) -> np.ndarray:
    """(K,) True where |Δv| is large enough for δ2 = 1/|Δv|²; False also where unseen (NaN)."""
    return (dv2 >= min_delta_v ** 2) & (dv2 > 0)


def guarded_dv2(dv2: np.ndarray, min_delta_v: float) -> np.ndarray:
    """|Δv|² (K,) for δ2, with 1 where it fails the guard (that A update is dropped by `guard`)."""
    if dv2.min() >= dv2_floor(min_delta_v):  # the common case (a NaN fails the test too)
        return dv2
    return np.where(delta_v_ok(dv2, min_delta_v), dv2, 1.0)


def trust_region(d_theta: np.ndarray, limit: float | None) -> np.ndarray:
    """Step 7's joint-space steps (K, L) scaled down to at most `limit` (None: no region)."""
    if limit is None:
        return d_theta
    norm2 = (d_theta * d_theta).sum(-1)
    if norm2.max() <= limit * limit:  # inside the region (NaN falls through to the scaling)
        return d_theta
    return d_theta * np.minimum(1.0, limit / np.maximum(np.sqrt(norm2), 1e-300))[:, None]


def guard(learner, dv2, theta_s, A_s, theta_star, A_star, h, h_out, v_i=None, looked=None):
    """Keep out of steps 6 and 8 what the cameras cannot teach or what diverged.

    dv2 (K,) |Δv|²; theta_s, theta_star (K, L); A_s, A_star (K, L, 4); h, h_out (K, N) the
    neighbourhoods of steps 6 and 8; v_i (K, 4) where the gross move was seen (None: as both
    moves); looked (K,) where the target was seen (None: everywhere). Returns θ*, A*, h, h_θ, h_A:
    where |Δv| is too small (counted in learner.guard_count) A* is A_s and h_A 0; where a move was
    unseen (learner.unseen_count) h_A is 0 too, and where the gross move was unseen θ* is θ_s and
    h_θ 0; where the target was unseen nothing is learnt at all. A network whose estimates are
    non-finite or beyond the bounds has diverged (learner.diverged_at, set to the step learner.t)
    and from now on learns nothing.
    """
    min_delta_v = learner.config.min_delta_v
    if (dv2.min() >= dv2_floor(min_delta_v) and not learner.diverged_at.max() >= 0  # the common case: no masks
            and np.abs(A_star).max() < A_LIMIT and np.abs(theta_star).max() < THETA_LIMIT):
        return theta_star, A_star, h, h_out, h_out
    a_ok = delta_v_ok(dv2, min_delta_v)
    seen = np.isfinite(dv2)  # the cameras saw both moves: Δv is known
    gross = seen if v_i is None else np.isfinite(v_i).all(-1)  # the gross move was seen: θ* is known
    bad = (a_ok & ~(np.abs(A_star).max(axis=(1, 2)) < A_LIMIT)) | (
        gross & ~(np.abs(theta_star).max(-1) < THETA_LIMIT))
    # A winner whose own θ_s or A_s is not finite (state damaged after the checks above,
    # e.g. by a later correction) makes every move unseen; that too is divergence.
    bad |= ~(np.isfinite(A_s).all(axis=(1, 2)) & np.isfinite(theta_s).all(-1))
    if looked is not None:  # no target seen: no move made, nothing learnt (not divergence)
        bad &= looked
    # A diverged network stops learning: its state stays as it was before this step.
    diverged = learner.diverged_at >= 0
    learner.diverged_at[bad & ~diverged] = learner.t
    active = learner.diverged_at < 0
    if looked is not None:
        active = active & looked
    learner.guard_count += seen & ~a_ok & active
    learner.unseen_count += ~seen & active
    theta_star = np.where((gross & active)[:, None], theta_star, theta_s)
    A_star = np.where((a_ok & active)[:, None, None], A_star, A_s)
    return theta_star, A_star, h * active[:, None], h_out * (gross & active)[:, None], h_out * (a_ok & active)[:, None]
