"""Rapid learning: reach in hundreds of movements instead of thousands (beyond the book, issue 15).

Changes to the book's learning, all from what the learner already has — the camera images
u, v_i, v_f and the joint angles θ_i, θ_f it commanded. The first three are on by default
(`RapidConfig()`); the pose memory, the previous version's way to the poses, takes the self-model's
place where an arm has none.

**A head start for the schedules.** The book's ε, ε', σ, σ' each run x_i (x_f / x_i)^p with
p = t / t_max over t_max = 10 000 steps. Here p rises to `input_progress` within `input_knee`
steps (300; progress 0.6) for the input map's ε and σ, and to `output_progress` within `output_knee`
steps (1500; 0.8) for the output maps' ε' and σ', holds there until the book's own t / t_max catches
up, and is the book's from then on (`KneeSchedule`). So the map unfolds and the cooperation narrows
in the first hundreds of steps, and the late rule, from t = progress × t_max on, is the book's.

**Replayed targets for the input map.** The input map (step 6) learns only where targets are
seen; the images u of the last `replay_buffer` (1000) targets are kept, and after each step
`replay` (16) of them, drawn at random, make step 6 again at this step's ε h_rs (never more than
a quarter of the targets kept). The arm does not move for them: the map unfolds as if it had been
shown 17 targets a step, so the nodes cover the work space sooner (what limits the error once the
poses and Jacobians are right: the gross move's error grows with |u − w_s|²). Only where there is a
self-model (by default): without one the input map runs ahead of what the poses can follow.

**A self-model** (vmc.beyond.self_model). Every move is an exact example (θ_j, v_j) of the camera-space
forward map v = f(θ), whose form (not its numbers) follows from a serial chain seen by pinhole
cameras; its coefficients are fitted from all the moves made (a decaying Gram matrix, `model_decay`
0.995 per step). Before each move enters the fit, the model predicts where the cameras will see it:
while its median miss over the last 50 gross moves is below `model_trust` (0.5) times the network's
own (|u − v_i|: where it meant to go against where it went), the network trusts it, and every
node r moves its pose one Gauss-Newton step towards what its w_r shows,
θ_r += J⁺ (w_r − f(θ_r)) (at most `model_step` rad), and its map onto the model's inverse
Jacobian, A_r += J⁺ (I − J A_r), J = ∂f/∂θ at θ_r and J⁺ its pseudo-inverse in the learner's
camera metric (for a redundant arm this keeps A_r's null-space part: vmc.model.redundant's choices
stand). The book's rule still runs underneath, unchanged. For `model_fast_steps` (1000) steps after
the start or an alarm the model is refitted and used every step, then every `model_every` (10).
A chain with more than `model_max_features` (250) features (3 per turning joint, multiplied: a
6- or 7-joint arm) has no self-model, and neither has a redundant arm (more joints than the input
map has dimensions): its moves span only a 3-D part of its joint space, and the fitted model is
free, and wrong, in the other directions. An arm outside the model's form (mimic joints) gets one
that predicts badly and is never trusted.

**Pose memory** (`memory=None`, the default: where the arm has no self-model, e.g. the 5-joint
arm; True / False: always / never). Every node r keeps a decaying, kernel-weighted
memory of the moves seen near its w_r,

    S_r = Σ_j λ^(t-j) g_rj,  Θ_r = Σ_j λ^(t-j) g_rj θ_j,  V_r = Σ_j λ^(t-j) g_rj v_j,
    g_rj = exp(-|v_j - w_r|² / 2ρ²)     (camera-space metric),

and after the book's step 8 its pose is pulled towards what those moves say it should be, each
moved to w_r along the node's own linear map:

    θ̂_r = Θ_r / S_r + A_r (w_r - V_r / S_r),     θ_r += S_r / (S_r + c) (θ̂_r - θ_r),

with c = `prior`. The kernel's radius ρ is `radius` node spacings, but no more than `miss_radius`
times the median gross miss |u - v_i| of the last 50 steps (once the book's Newton step θ* reaches
closer than the remembered moves lie, they would only blur it). λ = `decay` (0.98).

With fast re-learning (vmc.beyond.relearn) on, the memory, the self-model and the replayed targets of a
network are emptied at its alarm: after a change of the arm or the cameras, old moves teach the
wrong poses. Each step makes the book's two movements and no more: everything here only re-reads
them. The cost is NumPy work per step (the compiled kernel of the book's step leaves rapid
learning to NumPy): for a 3-joint arm, two 81 × 81 eigenproblems per network and a 4 × 3
pseudo-inverse per node. What was tried is in docs/beyond-the-book.md and
benchmarks/rapid_ideas.py.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..core.checks import ConfigError, number
from .relearn import node_spacing
from .self_model import features, fit, gram_update, inverse, n_features, predict


@dataclasses.dataclass(frozen=True)
class KneeSchedule:
    """x(t) = x_i (x_f / x_i)^p(t) with a head start: p(t) = max(t / t_max, knee_progress ·
    min(t / knee_t, 1)). p rises to `knee_progress` by `knee_t` steps, holds there until the book's
    own progress t / t_max catches up, and is the book's from then on (held at 1 past t_max).
    Used like `vmc.model.config.Schedule` (the same fields initial, final, t_max, name; callable on t)."""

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
    """The schedules' head start, replayed targets, the self-model and the pose memory (see the
    module docstring).

    input_knee, input_progress: ε and σ (input map) reach progress p = input_progress after
    input_knee steps (None: the schedules as configured); output_knee, output_progress: the same
    for ε' and σ' (output maps). memory: the pose memory on (None: where there is no self-model);
    decay: λ of the memory per step, in (0, 1]; radius: ρ of its kernel in node spacings, capped
    at miss_radius × the median gross miss (None: no cap); prior: c, the weight of a node's own
    θ_r against the remembered moves (> 0); spacing_every: steps between measurements of the node
    spacing. self_model: the self-model on; model_decay: its forgetting per step; model_trust:
    used while its median miss is below this times the network's; model_step: its largest pose
    step (rad); model_fast_steps, model_every: used every step for this many steps after a fresh
    start, then every model_every; model_max_features: no model for larger chains. replay:
    targets replayed through step 6 per step (0: none; None: 16 where there is a self-model, else
    none), from the last replay_buffer seen.
    """

    input_knee: float | None = 300
    output_knee: float | None = 1500
    input_progress: float = 0.6
    output_progress: float = 0.8
    memory: bool | None = None
    decay: float = 0.98
    radius: float = 0.5
    miss_radius: float | None = 1.0
    prior: float = 1.0
    spacing_every: int = 25
    self_model: bool = True
    model_decay: float = 0.995
    model_trust: float = 0.5
    model_step: float = 0.2
    model_max_features: int = 250
    model_every: int = 10
    model_fast_steps: int = 1000
    replay: int | None = None
    replay_buffer: int = 1000

    def __post_init__(self):
        # name: the checks of vmc.core.checks.number; None may stand for the optional ones.
        checks = {"input_knee": dict(positive=True), "output_knee": dict(positive=True),
                  "input_progress": dict(positive=True, maximum=1), "output_progress": dict(positive=True, maximum=1),
                  "decay": dict(positive=True, maximum=1), "radius": dict(positive=True),
                  "prior": dict(positive=True), "miss_radius": dict(positive=True),
                  "spacing_every": dict(minimum=1, integer=True), "model_decay": dict(positive=True, maximum=1),
                  "model_trust": dict(positive=True), "model_step": dict(positive=True),
                  "model_every": dict(minimum=1, integer=True), "model_fast_steps": dict(minimum=0, integer=True),
                  "model_max_features": dict(minimum=1, integer=True), "replay": dict(minimum=0, integer=True),
                  "replay_buffer": dict(minimum=1, integer=True)}
        optional = {"input_knee", "output_knee", "miss_radius", "replay"}
        for name, kind in checks.items():
            value = getattr(self, name)
            if not (value is None and name in optional):
                object.__setattr__(self, name, number(f"rapid {name}", value, **kind))
        if self.memory is not None and not isinstance(self.memory, (bool, np.bool_)):
            raise ConfigError(f"rapid memory must be True, False or None (where there is no self-model), "
                              f"got {self.memory!r}")
        if not isinstance(self.self_model, (bool, np.bool_)):
            raise ConfigError(f"rapid self_model must be True or False, got {self.self_model!r}")

    def schedules(self, schedules):
        """The learner's `Schedules` with this option's head start (ε, σ: input; ε', σ': output)."""
        def knee(s, t, progress):
            return s if t is None else KneeSchedule.of(s, t, progress)

        i, o = (self.input_knee, self.input_progress), (self.output_knee, self.output_progress)
        return dataclasses.replace(schedules, eps=knee(schedules.eps, *i), sigma=knee(schedules.sigma, *i),
                                   eps_out=knee(schedules.eps_out, *o), sigma_out=knee(schedules.sigma_out, *o))


_MISSES = 50  # gross misses remembered for the kernel's miss radius


def nanmedian_rows(x: np.ndarray) -> np.ndarray:
    """np.nanmedian(x, axis=1) of a (K, M) array, the same numbers 9 times faster for these small
    arrays (NumPy goes through masked arrays); NaN for a row without a number."""
    s = np.sort(x, axis=1)  # NaN last
    n = (~np.isnan(x)).sum(1)
    rows = np.arange(len(x))
    low, high = s[rows, np.maximum((n - 1) // 2, 0)], s[rows, n // 2]
    return np.where(n > 0, np.where(n % 2 == 1, low, (low + high) / 2), np.nan)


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
        # The self-model (vmc.beyond.self_model), made at the first step: its Gram matrices (K, 2, 3F, 3F),
        # coefficients (K, 2, 3, F), image normalisation (K, 4) each, and its recent prediction errors.
        self.gram = self.model = self.centre = self.scale = None
        self.model_errors = np.full((K, _MISSES), np.nan)
        self.trusted = np.zeros(K, dtype=bool)
        self.model_since = np.zeros(K, dtype=np.int64)  # the step it started afresh (0, an alarm, a failure)
        self.restarts: list[tuple[int, int]] = []  # (network, step) where a trusted model failed
        # The input map's replay: the images of the last targets (a ring), and its own generator.
        self.targets = np.full((K, config.replay_buffer, 4), np.nan)
        self.replay_rng = np.random.default_rng(20261216)

    def after_step(self, learner, move) -> None:
        """Called by the learner after step 8 (and fast re-learning): remember this step's two
        moves, then pull every node's θ_r towards its memory's pose, and, with the self-model,
        project θ_r and A_r onto what the model says. Changes learner.theta (and A) in place."""
        c = self.config
        w, m, t = learner.w, learner.metric, learner.t
        miss = move.u - move.v_gross
        self.misses[:, t % _MISSES] = np.sqrt(np.einsum("ki,ki,ki->k", miss, miss, m))
        fired = np.zeros(len(w), dtype=bool)
        if learner.relearn is not None:
            fired = learner.relearn.since == t  # an alarm this step: the old moves are out of date
        if self.replays(learner):
            self._replay(learner, move, fired)
        if c.memory or (c.memory is None and not self.modelled(learner)):
            self._remember(learner, move, fired)
        if self.modelled(learner):
            self._model_step(learner, move, fired)

    def _replay(self, learner, move, fired) -> None:
        """The input map's step 6 again for `replay` remembered target images (drawn from the last
        `replay_buffer` seen), at this step's ε h_rs: the map unfolds as if it had seen more targets."""
        c, t = self.config, learner.t
        self.targets[:, t % c.replay_buffer] = move.u
        self.targets[fired] = np.nan
        self.targets[fired, t % c.replay_buffer] = move.u[fired]
        count = min(t + 1, c.replay_buffer)
        # Never more replays than a quarter of the targets kept: after a fresh start (t = 0 or an
        # alarm) 16 draws from a handful of targets at a large ε would pull the map onto them.
        replays = min(self.replays(learner), int(np.isfinite(self.targets[..., 0]).sum(1).min()) // 4)
        active = ~learner.diverged
        k = np.arange(len(learner.w))
        m = learner.metric
        for _ in range(replays):
            u = self.targets[k, self.replay_rng.integers(0, count, len(k))]
            seen = np.isfinite(u).all(-1) & active
            u = np.where(seen[:, None], u, 0.0)
            diff = u[:, None, :] - learner.w
            dist2 = ((diff * diff) @ m[:, :, None])[..., 0]
            h, _ = learner._neighbourhoods(dist2.argmin(-1), dist2)
            learner.w += (h * seen[:, None])[..., None] * diff

    def replays(self, learner) -> int:
        """Targets replayed per step: `replay`, or (None) 16 where there is a self-model and none
        where there is not (without it the input map runs ahead of the poses: 0.046 after 300
        steps against 0.027 without replay, 3-joint arm; 5-joint arm with the pose memory: 0.0048
        after 1000 against 0.0035)."""
        c = self.config
        return c.replay if c.replay is not None else (16 if self.modelled(learner) else 0)

    def modelled(self, learner) -> bool:
        """Whether this learner's arm gets a self-model: on, at most model_max_features features,
        and not redundant (more joints than the input map has dimensions: its moves span only a
        3-D part of its joint space, and a model fitted to them is free, and wrong, in the other
        directions; measured on the 5-joint arm: 0.17 after 300 steps, not 0.02)."""
        c = self.config
        prismatic = np.asarray(learner.world.arm.prismatic, dtype=bool)
        return bool(c.self_model and n_features(prismatic) <= c.model_max_features
                    and learner.L <= len(learner.config.lattice_shape))

    def _typical_miss(self) -> np.ndarray:
        """(K,) the median gross miss of the last steps (NaN where none was seen)."""
        return nanmedian_rows(self.misses)  # a network whose last moves were all unseen: NaN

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

    def _model_step(self, learner, move, fired) -> None:
        """The self-model (vmc.beyond.self_model): check its prediction of this step's gross move, add both
        moves to its Gram matrices, refit, and where it predicts better than the network reaches,
        move every node's θ_r one Gauss-Newton step towards w_r and its A_r onto the model's
        inverse Jacobian (a correction A_r += J⁺ (I - J A_r) that keeps A_r's null-space part)."""
        c = self.config
        prismatic = np.asarray(learner.world.arm.prismatic, dtype=bool)
        F = n_features(prismatic)
        K, t = len(learner.w), learner.t
        if self.gram is None:
            self.gram = np.zeros((K, 2, 3 * F, 3 * F))
            self.centre, self.scale = learner.w.mean(1), learner.w.std(1) + 1e-12
        # At an alarm, start afresh — unless the model noticed the change itself and started afresh
        # within the last 50 steps (it notices at the first move; the alarm comes ~10 steps later).
        for k in np.flatnonzero(fired & (t - self.model_since >= _MISSES)):
            self.gram[k], self.model_errors[k], self.model_since[k] = 0.0, np.nan, t
            if self.model is not None:
                self.model[k] = np.nan
        active = ~learner.diverged
        norm = lambda v: (v - self.centre) / self.scale  # noqa: E731
        m = learner.metric
        if self.model is not None:
            with np.errstate(all="ignore"):
                predicted = predict(self.model, features(move.theta_gross, prismatic))
                err = (predicted - norm(move.v_gross)) * self.scale
                now = np.sqrt(np.einsum("ki,ki,ki->k", err, err, m))
            self.model_errors[:, t % _MISSES] = now
            # A trusted model that misses this move by more than it may: the arm or a camera has
            # changed (or the model was wrong). It starts afresh at once, before the inconsistent
            # moves rotate its eigenvector (the fit is flat in some directions: a gap of 1e-9).
            failed = self.trusted & (now > c.model_trust * self._typical_miss())
            for k in np.flatnonzero(failed):
                self.gram[k], self.model_errors[k], self.model_since[k], self.model[k] = 0.0, np.nan, t, np.nan
                self.trusted[k] = False
                self.restarts.append((int(k), int(t)))
        self.gram *= c.model_decay
        for v, theta in ((move.v_gross, move.theta_gross), (move.v_final, move.theta_final)):
            seen = np.isfinite(v).all(-1) & np.isfinite(theta).all(-1) & active
            gram_update(self.gram, features(np.where(seen[:, None], theta, 0.0), prismatic), norm(v),
                        seen.astype(float))
        # Refit and project every step while any network's model is young, then every model_every
        # steps (the book's step 8 moves θ_r and A_r little by then; a refit costs 2K eigenproblems).
        every = max(1, F // 27) if (t - self.model_since).min() < c.model_fast_steps else c.model_every
        if t % every or t < F // 2:
            return
        self.model = fit(self.gram)
        model_error = nanmedian_rows(self.model_errors)
        checked = np.isfinite(self.model_errors).sum(1) >= 10  # predictions it made before these moves
        trusted = active & checked & (model_error < c.model_trust * self._typical_miss())
        self.trusted = trusted
        if not trusted.any():
            return
        k = np.flatnonzero(trusted)
        theta, A, w = learner.theta[k], learner.A[k], learner.w[k]
        with np.errstate(all="ignore"):
            phi, dphi = features(theta, prismatic, derivatives=True)
            image, jac = predict(self.model[k], phi, dphi)
            J = jac * self.scale[k][:, None, :, None]  # d v / dθ (k, N, 4, L) in image units
            f = image * self.scale[k][:, None, :] + self.centre[k][:, None, :]
            Jp = inverse(J, m[k][:, None, :])  # (k, N, L, 4), in the camera metric
            d_theta = (Jp @ (w - f)[..., None])[..., 0]
            size = np.sqrt((d_theta * d_theta).sum(-1, keepdims=True))
            d_theta *= np.minimum(1.0, c.model_step / np.maximum(size, 1e-300))
            d_A = Jp @ (np.eye(4) - J @ A)
        ok = np.isfinite(d_theta).all(-1) & np.isfinite(d_A).all(axis=(-1, -2))
        learner.theta[k] += np.where(ok[..., None], d_theta, 0.0)
        learner.A[k] += np.where(ok[..., None, None], d_A, 0.0)
