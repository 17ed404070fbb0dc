"""The guards of the learning rule: what the cameras cannot teach, or what diverged, is kept out.

Step 7's δ2 = 1/|Δv|² needs |Δv| away from 0; an unseen move (NaN in the images) teaches
nothing; an estimate that is non-finite or beyond all plausible size means the network diverged,
and a diverged network learns nothing from then on. The trust region bounds step 7's joint-space
step (vmc's departure from the book, docs/model.md §7). The compiled kernel (vmc.model.kernel)
applies the same guards with the same limits.
"""

from __future__ import annotations

import numpy as np

# A network has diverged when an estimate of step 7 is non-finite or beyond these bounds (learned
# A entries are ~10², joint angles a few radians).
A_LIMIT = 1e9
THETA_LIMIT = 1e6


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


def guard(learner, dv2, theta_s, A_s, theta_star, A_star, h, h_out):
    """Keep out of steps 6 and 8 what the cameras cannot teach or what diverged.

    dv2 (K,) |Δv|²; theta_s, theta_star (K, L); A_s, A_star (K, L, 4); h, h_out (K, N) the
    neighbourhoods of steps 6 and 8. Returns θ*, A*, h, h_θ, h_A: where |Δv| is too small
    (counted in learner.guard_count) A* is A_s and h_A 0; where a move was unseen
    (learner.unseen_count) θ* is θ_s and h_θ 0 too; a network whose estimates are non-finite or
    beyond the bounds has diverged (learner.diverged_at, set to the step learner.t) and from now
    on learns nothing.
    """
    min_delta_v = learner.config.min_delta_v
    if (dv2.min() >= dv2_floor(min_delta_v) and not learner.diverged_at.max() >= 0  # the common case: no masks
            and np.abs(A_star).max() < A_LIMIT and np.abs(theta_star).max() < THETA_LIMIT):
        return theta_star, A_star, h, h_out, h_out
    a_ok = delta_v_ok(dv2, min_delta_v)
    seen = np.isfinite(dv2)  # the cameras saw both moves; an unseen one teaches nothing
    bad = (a_ok & ~(np.abs(A_star).max(axis=(1, 2)) < A_LIMIT)) | (
        seen & ~(np.abs(theta_star).max(-1) < THETA_LIMIT))
    # A winner whose own θ_s or A_s is not finite (state damaged after the checks above,
    # e.g. by a later correction) makes every move unseen; that too is divergence.
    bad |= ~(np.isfinite(A_s).all(axis=(1, 2)) & np.isfinite(theta_s).all(-1))
    # A diverged network stops learning: its state stays as it was before this step.
    diverged = learner.diverged_at >= 0
    learner.diverged_at[bad & ~diverged] = learner.t
    active = learner.diverged_at < 0
    learner.guard_count += seen & ~a_ok & active
    learner.unseen_count += ~seen & active
    theta_star = np.where((seen & active)[:, None], theta_star, theta_s)
    A_star = np.where((a_ok & active)[:, None, None], A_star, A_s)
    return theta_star, A_star, h * active[:, None], h_out * (seen & active)[:, None], h_out * (a_ok & active)[:, None]
