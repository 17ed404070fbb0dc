"""The pose memory: rapid learning's earlier way to the poses, where there is no self-model (issue 15).

Every node r keeps a decaying, kernel-weighted memory of the moves seen near its w_r,

    S_r = Σ_j λ^(t-j) g_rj,  Θ_r = Σ_j λ^(t-j) g_rj θ_j,  V_r = Σ_j λ^(t-j) g_rj v_j,
    g_rj = exp(-|v_j - w_r|² / 2ρ²)     (camera-space metric),

and after the book's step 8 its pose is pulled towards what those moves say it should be, each
moved to w_r along the node's own linear map:

    θ̂_r = Θ_r / S_r + A_r (w_r - V_r / S_r),     θ_r += S_r / (S_r + c) (θ̂_r - θ_r),

with c = `prior`. The kernel's radius ρ is `radius` node spacings, but no more than `miss_radius`
times the median gross miss |u - v_i| of the last 50 steps (once the book's Newton step θ* reaches
closer than the remembered moves lie, they would only blur it). λ = `decay` (0.98).
`RapidConfig(memory=None)` (the default) uses it where there is no self-model
(`RapidConfig(self_model=False)`); True / False: always / never. It stays in NumPy (a learner
with it takes the NumPy rule).
"""

from __future__ import annotations

import numpy as np

from .relearn import node_spacing


class PoseMemory:
    """The pose memory's part of `vmc.beyond.rapid.RapidLearning` (a mixin: its state lives on that
    object). State: weight S (K, N), weighted poses Θ (K, N, L) and images V (K, N, 4); spacing
    (K,) the node spacing last measured; cleared [(network, step)] the memories emptied at alarms."""

    def _init_memory(self, K: int, N: int, L: int) -> None:
        self.weight = np.zeros((K, N))
        self.poses = np.zeros((K, N, L))
        self.images = np.zeros((K, N, 4))
        self.spacing = np.zeros(K)
        self.cleared: list[tuple[int, int]] = []

    def _remember(self, learner, move, fired) -> None:
        c = self.config
        w, m, t = learner.w, learner.metric, learner.t
        if t % c.spacing_every == 0 or not self.spacing.all():
            self.spacing = np.array([node_spacing(w[k], m[k]) for k in range(len(w))])
        for k in np.flatnonzero(fired):
            self.weight[k], self.poses[k], self.images[k] = 0.0, 0.0, 0.0
            self.cleared.append((int(k), int(t)))
        if c.decay < 1:
            self.weight *= c.decay
            self.poses *= c.decay
            self.images *= c.decay
        rho = c.radius * self.spacing
        if c.miss_radius is not None:
            # No wider than the typical gross miss: once the book's Newton step θ* reaches from
            # closer than the remembered moves lie, they would blur it (and the memory fades).
            typical = self._typical_miss()
            rho = np.where(np.isfinite(typical), np.minimum(rho, c.miss_radius * typical), rho)
        rate = -0.5 / np.maximum(rho, 1e-300) ** 2  # (K,)
        active = ~learner.diverged
        for v, theta in ((move.v_gross, move.theta_gross), (move.v_final, move.theta_final)):
            seen = np.isfinite(v).all(-1) & np.isfinite(theta).all(-1) & active  # an unseen move teaches nothing
            v0 = np.where(seen[:, None], v, 0.0)
            d = w - v0[:, None, :]
            g = np.exp(((d * d) @ m[:, :, None])[..., 0] * rate[:, None]) * seen[:, None]  # (K, N)
            self.weight += g
            self.poses += g[..., None] * np.where(seen[:, None], theta, 0.0)[:, None, :]
            self.images += g[..., None] * v0[:, None, :]
        S = np.maximum(self.weight, 1e-300)[..., None]
        pose = self.poses / S + (learner.A @ (w - self.images / S)[..., None])[..., 0]
        pull = (self.weight / (self.weight + c.prior))[..., None]
        # A diverged network's state stays as it was (its A_r may be non-finite: no 0 × NaN here).
        learner.theta += np.where(active[:, None, None], pull * (pose - learner.theta), 0.0)
