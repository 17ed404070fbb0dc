"""Redundant arms: choosing among the many joint angles that reach the same target (docs/model.md §8).

With L joints and a 3-D task, every target is reached by an (L - 3)-dimensional family of joint
angles (the self-motion manifold). The book's rule (docs/model.md §3) has no term that picks one: write
A = B⁺ + Z with B the forward Jacobian du/dθ and B Z = 0; the secant update of step 7 only makes
A* Δv = Δθ for the Δθ that A itself commanded, so Z is invisible to learning and θ* drifts along
the null space of B. This module adds the minimum-norm choice of eq. 11.21 and the mid-range cost
of eq. 11.17, both projected onto the null space of a forward Jacobian the learner *learns* from
its own movements:

    B_r  (4 × L) per node, learned by Widrow-Hoff from the corrective move's (Δθ, Δv) pair,
         B* = B_s + (Δv - B_s Δθ) Δθᵀ / |Δθ|²,  B_r += ε' h'_rs (B* - B_r)  (step 8's rule);
    N_s  the projector onto the (L - 3) directions that B_s moves least (its null space);
    A*  ← A* - μ N_s A*                (laziness: remove the null-space part of A*, eq. 11.21);
    θ*  ← θ* - β N_s (θ* - θ⁰)         (mid-range: descend eq. 11.17 within the null space).

Both corrections lie in the null space of B_s, so to first order they do not change where the arm
goes. Nothing here uses the true Jacobian, forward kinematics, segment lengths or camera poses:
only commanded joint angles and camera images.
"""

from __future__ import annotations

import numpy as np



def null_space_projector(B: np.ndarray, task_dim: int, row_weights: np.ndarray | None = None) -> np.ndarray:
    """Projector (..., L, L) onto the L - task_dim joint directions that B (..., m, L) moves least.

    B maps joint-angle changes to image changes. Its rank is task_dim (the image of the 3-D work
    space is a 3-D manifold in the 4-D camera space), so the right-singular vectors beyond the
    first task_dim span its null space. `row_weights` (..., m) scale B's rows first (the camera-space
    metric), so that a camera with a small image counts as much as one with a large image.
    """
    B = np.asarray(B, dtype=float)
    L = B.shape[-1]
    if not 0 <= task_dim <= L:
        raise ValueError(f"task_dim must lie in 0..{L}, got {task_dim}")
    if row_weights is not None:
        B = B * np.asarray(row_weights)[..., :, None]
    if task_dim == L:
        return np.zeros(B.shape[:-2] + (L, L))
    # Full SVD: vh (..., L, L); its rows past the first task_dim span the least-moved directions.
    _, _, vh = np.linalg.svd(B, full_matrices=True)
    null = vh[..., task_dim:, :]  # (..., L - task_dim, L)
    return np.swapaxes(null, -1, -2) @ null


def secant_update(B_s: np.ndarray, d_theta: np.ndarray, dv: np.ndarray) -> np.ndarray:
    """Widrow-Hoff target B* = B_s + (Δv - B_s Δθ) Δθᵀ / |Δθ|²: B* Δθ = Δv, other directions kept.

    B_s (K, m, L), d_theta (K, L), dv (K, m). Rows with |Δθ| = 0 or non-finite data return B_s.
    """
    d2 = np.einsum("kl,kl->k", d_theta, d_theta)
    ok = np.isfinite(d2) & (d2 > 0) & np.all(np.isfinite(dv), axis=-1)
    safe_dtheta = np.where(ok[:, None], d_theta, 0.0)
    residual = np.where(ok[:, None], dv, 0.0) - np.einsum("kml,kl->km", B_s, safe_dtheta)
    scale = np.where(ok, 1.0 / np.where(ok, d2, 1.0), 0.0)
    return B_s + (residual * scale[:, None])[..., None] * safe_dtheta[:, None, :]


def midrange(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """θ⁰ of eq. 11.17: the middle of each joint's range (0 for unlimited joints)."""
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    both = np.isfinite(lower) & np.isfinite(upper)
    return np.where(both, 0.5 * (np.where(both, lower, 0) + np.where(both, upper, 0)), 0.0)


class NullSpaceResolver:
    """The learned forward Jacobians B (K, N, m, L) and the null-space corrections of step 7.

    Used by `Learner` when `Config.null_space == "learned"` and the arm has more joints than the
    task has dimensions. `adjust` changes θ* and A* in step 7; `learn` updates B in step 8.

    explore > 0 adds one exploratory movement per learning step: from θ_f, a step of `explore`
    radians in a random direction of the *learned* null space N_s. Where B_s is right the cameras
    see no motion; where it is wrong the motion they see teaches B the directions the corrective
    moves never take (they only move within the range of A_s, so B would stay blind elsewhere).
    """

    def __init__(self, K: int, N: int, L: int, m: int, task_dim: int, theta0: np.ndarray,
                 metric: np.ndarray, null_gain: float, midrange_gain: float, explore: float = 0.0,
                 move=None, rngs=None):
        self.task_dim = task_dim
        self.theta0 = np.asarray(theta0, dtype=float)
        self.row_weights = np.sqrt(np.asarray(metric, dtype=float))  # (K, m)
        self.null_gain = float(null_gain)
        self.midrange_gain = float(midrange_gain)
        self.explore = float(explore)
        if self.explore and (move is None or rngs is None):
            raise ValueError("exploration needs the world's move and one generator per network")
        self.move, self.rngs = move, rngs
        self.B = np.zeros((K, N, m, L))
        self._B_star = None
        self.last_projector = None

    def projector(self, B: np.ndarray) -> np.ndarray:
        return null_space_projector(B, self.task_dim, self.row_weights[:, None, :] if B.ndim == 4 else self.row_weights)

    def adjust(self, s: np.ndarray, theta_star: np.ndarray, A_star: np.ndarray, theta_i: np.ndarray,
               v_i: np.ndarray, theta_f: np.ndarray, v_f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step 7's estimates with the null-space corrections: (θ*, A*) of shapes (K, L), (K, L, m)."""
        k = np.arange(self.B.shape[0])
        B_star = secant_update(self.B[k, s], theta_f - theta_i, v_f - v_i)
        P = self.projector(B_star)
        if self.explore:
            g = np.stack([rng.standard_normal(self.theta0.shape[0]) for rng in self.rngs])
            g = np.einsum("kij,kj->ki", P, g)
            step = g * (self.explore / np.maximum(np.linalg.norm(g, axis=-1, keepdims=True), 1e-300))
            # From θ_f (seen at v_f); where v_f is unseen the pair is skipped by secant_update.
            v_e = self.move(np.where(np.isfinite(theta_f), theta_f, 0.0) + step)
            B_star = secant_update(B_star, step, v_e - v_f)
            # N_s stays the one computed before this pair (one SVD per step; recomputing it here
            # measured the same errors, 8 seeds, 6000 steps).
        self._B_star = B_star
        self.last_projector = P
        if self.null_gain:
            A_star = A_star - self.null_gain * (P @ A_star)
        if self.midrange_gain:
            theta_star = theta_star - self.midrange_gain * np.einsum("kij,kj->ki", P, theta_star - self.theta0)
        return theta_star, A_star

    def learn(self, h_out: np.ndarray) -> None:
        """Step 8 for B: B_r += h_out (B* - B_r), h_out (K, N) the masked ε' h'_rs of the A update."""
        if self._B_star is None:
            return
        self.B += h_out[..., None, None] * (self._B_star[:, None] - self.B)
        self._B_star = None
