"""Rapid learning: reach in hundreds of movements instead of thousands (beyond the book, issues 15, 25).

Changes to the book's learning, all from what the learner already has — the camera images
u, v_i, v_f and the joint angles θ_i, θ_f it commanded. The first three are on by default
(`RapidConfig()`); the pose memory, the previous version's way to the poses, takes the self-model's
place where it is switched off.

**A head start for the schedules.** The book's ε, ε', σ, σ' each run x_i (x_f / x_i)^p with
p = t / t_max over t_max = 10 000 steps. Here p rises to `input_progress` within `input_knee`
steps (300; progress 0.6) for the input map's ε and σ, and to `output_progress` within `output_knee`
steps (1500; 0.8) for the output maps' ε' and σ', holds there until the book's own t / t_max catches
up, and is the book's from then on (`KneeSchedule`). So the map unfolds and the cooperation narrows
in the first hundreds of steps, and the late rule, from t = progress × t_max on, is the book's.

**Replayed targets for the input map.** The input map (step 6) learns only where targets are
seen; the images u of the last `replay_buffer` (1000) targets are kept, and after each step
`replay` (16) of them, drawn at random, make step 6 again at this step's ε h_rs (never more than
a quarter of the targets a network kept). The arm does not move for them: the map unfolds as if
it had been shown 17 targets a step, so the nodes cover the work space sooner (what limits the
error once the poses and Jacobians are right: the gross move's error grows with |u − w_s|²).
Only where there is a self-model (by default): without one the input map runs ahead of what the
poses can follow. Each network draws its replays from its own generator (its seed's), so a seed
learns the same alone or beside others.

**A self-model** (vmc.beyond.self_model, vmc.beyond.chain): the arm and the cameras as a serial
chain seen by two pinhole cameras, its numbers fitted from the moves; while it predicts the moves
better than the network reaches them, every node's pose and map move onto what it says. Any arm:
the model has 6 numbers per joint, so a redundant or a 7-joint arm gets one as the 3-joint arm does.

**The pose memory** (vmc.beyond.pose_memory): where the self-model is off.

With fast re-learning (vmc.beyond.relearn) on, the memory, the self-model's moves and the replayed
targets of a network are emptied at its alarm: after a change of the arm or the cameras, old moves
teach the wrong poses. Each step makes the book's two movements and no more: everything here only
re-reads them. The per-step work is compiled with the book's step (vmc.beyond.rapid_kernel) where
the kernel covers the learner; the model fits (a few dozen, growing rarer) stay in NumPy.
What was tried is in docs/beyond-the-book.md and benchmarks/rapid_ideas.py.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..core.checks import ConfigError, number
from .pose_memory import PoseMemory
from .self_model import SelfModel, nanmedian_rows

__all__ = ["KneeSchedule", "RapidConfig", "RapidLearning", "nanmedian_rows"]


@dataclasses.dataclass(frozen=True)
class KneeSchedule:
    """x(t) = x_i (x_f / x_i)^p(t) with a head start: p(t) = max(t / t_max, knee_progress ·
    min(t / knee_t, 1)). p rises to `knee_progress` by `knee_t` steps, holds there until the book's
    own progress t / t_max catches up, and is the book's from then on (held at 1 past t_max).
    Used like `vmc.core.schedules.Schedule` (the same fields initial, final, t_max, name; callable on t)."""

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
        if isinstance(t, (int, float)):  # the learner's hot path: plain floats (the same numbers)
            return min(max(t / self.t_max, self.knee_progress * min(t / self.knee_t, 1.0)), 1.0)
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
    module docstring and vmc.beyond.self_model's).

    input_knee, input_progress: ε and σ (input map) reach progress p = input_progress after
    input_knee steps (None: the schedules as configured); output_knee, output_progress: the same
    for ε' and σ' (output maps). memory: the pose memory on (None: where there is no self-model);
    decay: λ of the memory per step, in (0, 1]; radius: ρ of its kernel in node spacings, capped
    at miss_radius × the median gross miss (None: no cap); prior: c, the weight of a node's own
    θ_r against the remembered moves (> 0); spacing_every: steps between measurements of the node
    spacing. self_model: the self-model on; model_trust: used while its median miss is below this
    times the network's, or below model_noise_trust times the image noise its fit measured;
    model_noise_fail: a trusted model that misses one move by more than model_trust times the
    network's miss and this times the noise starts afresh; model_step: its largest pose step
    (rad); model_moves: the moves it is fitted to (the last seen); model_growth: it is refitted when
    the moves seen since it started have grown by this fraction; model_dirty: a node that step 8
    moved by this much of its way, or model_drift: whose w_r moved by this many typical gross
    misses, since it last moved onto the model does so again at once; model_sweep: every node does
    within this many steps. replay:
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
    model_trust: float = 0.5
    model_noise_trust: float = 2.0
    model_noise_fail: float = 8.0
    model_step: float = 0.2
    model_moves: int = 600
    model_growth: float = 0.25
    model_dirty: float = 1e-3
    model_drift: float = 0.3
    model_stuck: float = 3.0
    model_sweep: int = 50
    replay: int | None = None
    replay_buffer: int = 1000

    def __post_init__(self):
        # name: the checks of vmc.core.checks.number; None may stand for the optional ones.
        checks = {"input_knee": dict(positive=True), "output_knee": dict(positive=True),
                  "input_progress": dict(positive=True, maximum=1), "output_progress": dict(positive=True, maximum=1),
                  "decay": dict(positive=True, maximum=1), "radius": dict(positive=True),
                  "prior": dict(positive=True), "miss_radius": dict(positive=True),
                  "spacing_every": dict(minimum=1, integer=True), "model_trust": dict(positive=True),
                  "model_noise_trust": dict(positive=True), "model_noise_fail": dict(positive=True),
                  "model_step": dict(positive=True), "model_moves": dict(minimum=16, integer=True),
                  "model_growth": dict(positive=True), "model_dirty": dict(positive=True),
                  "model_drift": dict(positive=True), "model_stuck": dict(positive=True),
                  "model_sweep": dict(minimum=1, integer=True), "replay": dict(minimum=0, integer=True),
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


_MISSES = 50  # gross misses remembered for the trust test and the kernel's miss radius
# A replay leaves out the nodes whose weight is below this fraction of its winner's (ε h_rs < 1e-8 ε):
# they would move by less than 1e-8 of their distance to the target, and they are most of the nodes
# a late step's neighbourhood reaches (its σ is 0.4 spacings until t = 6000).
REPLAY_CUT = 1e-8


class RapidLearning(SelfModel, PoseMemory):
    """Rapid learning's state for K networks of N nodes and L joints, and its part of each step.

    Its own: misses (K, 50) the last gross misses |u − v_i| (a ring per network); targets (K, B, 4)
    the images of the last B = replay_buffer targets (a ring) and replay_rngs one generator per
    network. The self-model's and the pose memory's state are listed by their classes (mixins:
    everything lives on this one object, so that a saved map keeps it whole).
    """

    def __init__(self, config: RapidConfig, K: int, N: int, L: int, seeds=None):
        seeds = tuple(range(K)) if seeds is None else tuple(seeds)
        self.config = config
        self.misses = np.full((K, _MISSES), np.nan)
        self.targets = np.full((K, config.replay_buffer, 4), np.nan)
        self.replay_rngs = [np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(4,))) for seed in seeds]
        self._init_memory(K, N, L)
        self._init_self_model(K, N, L, seeds)

    def before_step(self, learner, networks=slice(None)) -> None:
        """Called by the learner before each step (of some networks): fit the self-models that are due."""
        if self.modelled(learner):
            self.normalise_images(learner)
            if self.fits_due(learner, networks).any():
                self.fit_models(learner, networks)
            self.w_before = learner.w.copy()  # how far the step moves each w_r (the nodes due)

    def after_step(self, learner, move, moved: np.ndarray | None = None) -> None:
        """Called by the learner after step 8 (and fast re-learning), with moved (K, N) the weights
        by which step 8 moved each node's θ_r and A_r (None: none): remember this step's target and
        moves, replay targets, then (with the self-model) check and use it, or pull the poses
        towards the memory's. Changes learner.w, theta and A in place."""
        c = self.config
        m, t = learner.metric, learner.t
        miss = move.u - move.v_gross
        self.misses[:, t % _MISSES] = np.sqrt(np.einsum("ki,ki,ki->k", miss, miss, m))
        fired = np.zeros(len(m), dtype=bool)
        if learner.relearn is not None:
            fired = learner.relearn.since == t  # an alarm this step: the old moves are out of date
        if self.replays(learner):
            self._replay(learner, move, fired)
        if c.memory or (c.memory is None and not self.modelled(learner)):
            self._remember(learner, move, fired)
        if self.modelled(learner):
            self.model_after_step(learner, move, fired, moved)

    def _replay(self, learner, move, fired) -> None:
        """The input map's step 6 again for `replay` remembered target images (drawn from the last
        `replay_buffer` seen), at this step's ε h_rs: the map unfolds as if it had seen more targets."""
        c, t = self.config, learner.t
        B = c.replay_buffer
        self.targets[:, t % B] = move.u
        self.targets[fired] = np.nan
        self.targets[fired, t % B] = move.u[fired]
        count = min(t + 1, B)
        R = self.replays(learner)
        # Never more replays than a quarter of the targets a network kept: after a fresh start (t = 0
        # or an alarm) 16 draws from a handful of targets at a large ε would pull the map onto them.
        # The draws, R per step whatever that number, are the network's own.
        replays = np.minimum(R, np.isfinite(self.targets[..., 0]).sum(1) // 4)
        slots = (np.stack([g.random(R) for g in self.replay_rngs]) * count).astype(np.int64)  # (K, R)
        active = ~learner.diverged
        k = np.arange(len(learner.w))
        m = learner.metric
        for i in range(R):
            u = self.targets[k, slots[:, i]]
            seen = np.isfinite(u).all(-1) & active & (i < replays)
            if not seen.any():
                continue
            u = np.where(seen[:, None], u, 0.0)
            diff = u[:, None, :] - learner.w
            dist2 = ((diff * diff) @ m[:, :, None])[..., 0]
            h, _ = learner._neighbourhoods(dist2.argmin(-1), dist2)
            h = np.where(h >= REPLAY_CUT * h.max(-1, keepdims=True), h, 0.0) * seen[:, None]
            learner.w += h[..., None] * diff

    def replays(self, learner) -> int:
        """Targets replayed per step: `replay`, or (None) 16 where there is a self-model and none
        where there is not (without it the input map runs ahead of the poses: 0.046 after 300
        steps against 0.027 without replay, 3-joint arm; 5-joint arm with the pose memory: 0.0048
        after 1000 against 0.0035)."""
        c = self.config
        return c.replay if c.replay is not None else (16 if self.modelled(learner) else 0)

    def compiled(self, learner) -> bool:
        """Whether vmc.model.kernel takes this part of the step too: with the self-model and without
        the pose memory."""
        return self.modelled(learner) and not self.config.memory

    def modelled(self, learner) -> bool:
        """Whether this learner's arm gets a self-model (the option on: any serial chain)."""
        return bool(self.config.self_model)

    def _typical_miss(self) -> np.ndarray:
        """(K,) the median gross miss of the last steps (NaN where none was seen)."""
        return nanmedian_rows(self.misses)  # a network whose last moves were all unseen: NaN
