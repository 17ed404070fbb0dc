"""Rapid learning: reach in hundreds of movements instead of thousands (beyond the book, issue 15).

Two changes to the book's learning, both from what the learner already has — the camera images
u, v_i, v_f and the joint angles θ_i, θ_f it commanded:

**A head start for the schedules.** The book's ε, ε', σ, σ' each run x_i (x_f / x_i)^p with
p = t / t_max over t_max = 10 000 steps. Here p rises to `input_progress` within `input_knee`
steps (700; progress 0.6) for the input map's ε and σ, and to `output_progress` within `output_knee` steps
(1500; 0.8) for the output maps' ε' and σ', holds there until the book's own t / t_max catches up, and
is the book's from then on (`KneeSchedule`). So the map unfolds and the cooperation narrows in the
first hundreds of steps, and the late rule, from t = progress × t_max on, is the book's.

**Pose memory.** A learning step moves the arm twice, and each move is an exact example of the
inverse map: the pose θ_j was seen at v_j. The book uses them once, for the winner's θ* and A*.
Here every node r also keeps a decaying, kernel-weighted memory of the moves seen near its w_r,

    S_r = Σ_j λ^(t-j) g_rj,  Θ_r = Σ_j λ^(t-j) g_rj θ_j,  V_r = Σ_j λ^(t-j) g_rj v_j,
    g_rj = exp(-|v_j - w_r|² / 2ρ²)     (camera-space metric),

and after the book's step 8 its pose is pulled towards what those moves say it should be, each
moved to w_r along the node's own linear map:

    θ̂_r = Θ_r / S_r + A_r (w_r - V_r / S_r),     θ_r += S_r / (S_r + c) (θ̂_r - θ_r),

with c = `prior` (how many moves' worth the node's own θ_r counts for). The kernel's radius ρ
is `radius` node spacings, but no more than `miss_radius` times the median gross miss
|u - v_i| of the last 50 steps: the book's Newton step θ* reaches the winner's pose from the
gross move, and once that is closer than the remembered moves lie, they would only blur it, so
the memory fades as the misses shrink (measured: without this cap the error at 7000 steps was
0.0012-0.0013, against the book's 0.0009). So a node that has
never won still learns from every move seen near it, not only through the winner's θ*. The
decay λ = `decay` (0.98) forgets moves commanded by an older, worse map and moves seen before a
change of the world; the node spacing (median distance to the nearest other node, camera-space
metric) is re-measured every `spacing_every` steps as the input map unfolds. With fast
re-learning (vmc.relearn) on, a network's memory is emptied at its alarm: after a change of the
arm or the cameras, old moves teach the wrong poses.

Each step makes the book's two movements and no more: the memory only re-reads them. The cost is
two (K, N, 4) kernel evaluations per step (NumPy; a compiled kernel of the book's step leaves
this part to NumPy). What was tried and did no better is in docs/beyond-the-book.md.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from .checks import ConfigError, number
from .relearn import node_spacing


@dataclasses.dataclass(frozen=True)
class KneeSchedule:
    """x(t) = x_i (x_f / x_i)^p(t) with a head start: p(t) = max(t / t_max, knee_progress ·
    min(t / knee_t, 1)). p rises to `knee_progress` by `knee_t` steps, holds there until the book's
    own progress t / t_max catches up, and is the book's from then on (held at 1 past t_max).
    Used like `vmc.config.Schedule` (the same fields initial, final, t_max, name; callable on t)."""

    initial: float
    final: float
    t_max: float
    name: str
    knee_t: float
    knee_progress: float

    @classmethod
    def of(cls, schedule, knee_t: float, knee_progress: float) -> "KneeSchedule":
        """The knee form of a book `Schedule` (or of a KneeSchedule: its own ends and t_max)."""
        return cls(schedule.initial, schedule.final, schedule.t_max, schedule.name, knee_t, knee_progress)

    def progress(self, t):
        """p(t) in [0, 1], the fraction of the way from x_i to x_f in log space."""
        t = np.asarray(t, dtype=float)
        return np.minimum(np.maximum(t / self.t_max, self.knee_progress * np.minimum(t / self.knee_t, 1.0)), 1.0)

    def __call__(self, t):
        if self.initial == 0:
            return 0.0 * np.asarray(t, dtype=float) if np.ndim(t) else 0.0
        value = self.initial * (self.final / self.initial) ** self.progress(t)
        return float(value) if np.ndim(value) == 0 else value


@dataclasses.dataclass(frozen=True)
class RapidConfig:
    """The schedules' head start and the pose memory (see the module docstring).

    input_knee, input_progress: ε and σ (input map) reach progress p = input_progress after
    input_knee steps (None: the schedules as configured); output_knee, output_progress: the same
    for ε' and σ' (output maps). decay: λ of the memory per step, in (0, 1]; radius: ρ of its
    kernel in node spacings, capped at miss_radius × the median gross miss (None: no cap);
    prior: c, the weight of a node's own θ_r against the remembered moves (> 0);
    spacing_every: steps between measurements of the node spacing.
    memory=False: the head start alone.
    """

    input_knee: float | None = 700
    output_knee: float | None = 1500
    input_progress: float = 0.6
    output_progress: float = 0.8
    memory: bool = True
    decay: float = 0.98
    radius: float = 0.5
    miss_radius: float | None = 1.0
    prior: float = 1.0
    spacing_every: int = 25

    def __post_init__(self):
        for name in ("input_knee", "output_knee"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, number(f"rapid {name}", getattr(self, name), positive=True))
        for name in ("input_progress", "output_progress"):
            object.__setattr__(self, name, number(f"rapid {name}", getattr(self, name), positive=True, maximum=1))
        if not isinstance(self.memory, (bool, np.bool_)):
            raise ConfigError(f"rapid memory must be True or False, got {self.memory!r}")
        object.__setattr__(self, "decay", number("rapid decay", self.decay, positive=True, maximum=1))
        object.__setattr__(self, "radius", number("rapid radius", self.radius, positive=True))
        object.__setattr__(self, "prior", number("rapid prior", self.prior, positive=True))
        if self.miss_radius is not None:
            object.__setattr__(self, "miss_radius", number("rapid miss_radius", self.miss_radius, positive=True))
        object.__setattr__(self, "spacing_every", number("rapid spacing_every", self.spacing_every, minimum=1,
                                                         integer=True))

    def schedules(self, schedules):
        """The learner's `Schedules` with this option's head start (ε, σ: input; ε', σ': output)."""
        def knee(s, t, progress):
            return s if t is None else KneeSchedule.of(s, t, progress)

        i, o = (self.input_knee, self.input_progress), (self.output_knee, self.output_progress)
        return dataclasses.replace(schedules, eps=knee(schedules.eps, *i), sigma=knee(schedules.sigma, *i),
                                   eps_out=knee(schedules.eps_out, *o), sigma_out=knee(schedules.sigma_out, *o))


_MISSES = 50  # gross misses remembered for the kernel's miss radius


class PoseMemory:
    """Per network and node, the decaying kernel sums of remembered moves: weight S (K, N),
    weighted poses Θ (K, N, L) and weighted images V (K, N, 4); spacing (K,) the node spacing
    last measured; cleared (list of (network, step)) the memories emptied at alarms."""

    def __init__(self, config: RapidConfig, K: int, N: int, L: int):
        self.config = config
        self.weight = np.zeros((K, N))
        self.poses = np.zeros((K, N, L))
        self.images = np.zeros((K, N, 4))
        self.spacing = np.zeros(K)
        self.misses = np.full((K, _MISSES), np.nan)  # the last gross misses |u - v_i|, a ring per network
        self.cleared: list[tuple[int, int]] = []

    def after_step(self, learner, move) -> None:
        """Called by the learner after step 8 (and fast re-learning): remember this step's two
        moves, then pull every node's θ_r towards its memory's pose. Changes learner.theta in place."""
        c = self.config
        if not c.memory:
            return
        w, m, t = learner.w, learner.metric, learner.t
        if t % c.spacing_every == 0 or not self.spacing.all():
            self.spacing = np.array([node_spacing(w[k], m[k]) for k in range(len(w))])
        if learner.relearn is not None:
            fired = learner.relearn.since == t  # an alarm this step: the old moves are out of date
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
            miss = move.u - move.v_gross
            self.misses[:, t % _MISSES] = np.sqrt(np.einsum("ki,ki,ki->k", miss, miss, m))
            with warnings.catch_warnings():  # a network whose last moves were all unseen: NaN
                warnings.simplefilter("ignore", RuntimeWarning)
                typical = np.nanmedian(self.misses, axis=1)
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
