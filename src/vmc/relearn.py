"""Fast re-learning after a sudden change of the arm or the cameras, noticed from the cameras alone.

**Detection.** Every learning step the cameras see how far the gross move missed the target,
e_i = |u - v_i| (in the learner's camera-space metric). During normal learning e_i only falls. A
change of the world (a lengthened segment, a shifted camera) makes it jump for every target at
once. The detector keeps, per network, the last `window + reference` values of log e_i and raises
an alarm when the median of the last `window` steps exceeds `factor` times the median of the
`reference` steps before them (no alarms before `warmup` steps, while e_i still falls by orders of
magnitude). Nothing but u and v_i — what the learner already sees — enters. In normal learning
(8 seeds × 10 000 steps) the ratio stays below 2.7; the 0.05 extension makes it 15-20.

**Response.** At t ≈ 7000 the book's output learning is nearly winner-only (σ' ≈ 0.15), so each of
336 nodes is corrected about once in 300 steps: that is why it needs thousands of steps to
recover. A change of the world is smooth across the work space, so the correction the winner
learns, Δθ = θ* - θ_s and ΔA = A* - A_s, is nearly the one its neighbours need. For `duration`
steps after an alarm, every node r ≠ s also receives that increment,
    θ_r += g_r Δθ,   A_r += a g_r ΔA,   w_r += b g_r (u - w_s),
    g_r = γ(τ) exp(-|w_r - w_s|² / 2ρ(τ)²)   (camera-space metric),
with γ falling linearly from `strength` to 0 and ρ shrinking from `radius` to `radius_final`
typical node spacings, as σ does in the book's schedules. The w term lets the input map follow an
image that moved (a shifted camera): averaged over targets, u - w_s is how far the image of the
winner's cell moved. Unlike re-raising σ' (which pulls neighbours towards the winner's own θ*
and blurs the map; measured: 0.0033 after 300 steps against 0.0015), the increment keeps each
node's own place on the map. The book's update of the winner is left as it is; when the response
ends, the book's rule alone goes on. Nothing here depends on the lattice, so it serves the neural
gas too. What was tried and did no better is listed in docs/beyond-the-book.md.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np


def _fail(message: str):
    from .config import ConfigError  # config imports this module; import late to avoid a cycle

    raise ConfigError(message)


def _positive(name, value, integer=False, minimum=None):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value):
        _fail(f"relearn {name} must be a finite number, got {value!r}")
    if integer and int(value) != value:
        _fail(f"relearn {name} must be a whole number, got {value!r}")
    if minimum is not None and value < minimum:
        _fail(f"relearn {name} must be >= {minimum}, got {value!r}")
    if minimum is None and not value > 0:
        _fail(f"relearn {name} must be > 0, got {value!r}")
    return int(value) if integer else float(value)


@dataclasses.dataclass(frozen=True)
class RelearnConfig:
    """Change detection and the fast re-learning response (see the module docstring).

    Detection: `window`, `reference`, `factor`, `warmup`. Response: for `duration` steps after an
    alarm, neighbours get the winner's increments with weight γ(τ) exp(-d² / 2ρ(τ)²):
    γ falls linearly from `strength` to 0, ρ shrinks from `radius` to `radius_final` node
    spacings (as σ does in the book's schedules); ΔA is passed on at `a_strength` times γ.
    `respond=False` only detects (and records alarms); the book's rule is then untouched.
    """

    window: int = 25
    reference: int = 300
    factor: float = 5.0
    warmup: int = 1000
    duration: int = 300
    strength: float = 0.5
    radius: float = 4.0
    radius_final: float = 1.0
    a_strength: float = 0.5
    w_strength: float = 0.1
    respond: bool = True

    def __post_init__(self):
        for name in ("window", "reference", "duration"):
            object.__setattr__(self, name, _positive(name, getattr(self, name), integer=True, minimum=1))
        object.__setattr__(self, "warmup", _positive("warmup", self.warmup, integer=True, minimum=0))
        for name in ("radius", "radius_final", "strength", "factor"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        object.__setattr__(self, "a_strength", _positive("a_strength", self.a_strength, minimum=0))
        object.__setattr__(self, "w_strength", _positive("w_strength", self.w_strength, minimum=0))
        if self.factor <= 1:
            _fail(f"relearn factor must be > 1 (a rise of the error), got {self.factor}")
        for name in ("strength", "a_strength", "w_strength"):
            if getattr(self, name) > 1:
                _fail(f"relearn {name} must lie in [0, 1], got {getattr(self, name)}")


class ReLearner:
    """Per-network change detector and response for a learner of K networks.

    alarms: list of (network index, step) for every alarm raised; since (K,) the step of each
    network's latest alarm (-1: none); spacing (K,) the node spacing (camera-space metric) at it.
    """

    def __init__(self, config: RelearnConfig, K: int):
        self.config = config
        self.K = K
        self.history = np.full((K, config.window + config.reference), np.nan)
        self.alarms: list[tuple[int, int]] = []
        self.since = np.full(K, -1, dtype=np.int64)
        self.spacing = np.zeros(K)

    # --- detection ----------------------------------------------------------------------------

    def observe(self, t: int, u: np.ndarray, v_i: np.ndarray, metric: np.ndarray) -> np.ndarray:
        """Record the gross misses of step t; return (K,) True where an alarm is raised now."""
        c = self.config
        miss = u - v_i
        e = np.sqrt(np.einsum("ki,ki,ki->k", miss, miss, metric))
        # An end effector the cameras lost counts as a huge miss (the image is ~0.1 wide).
        e = np.where(np.isfinite(e), e, 1.0)
        self.history[:, :-1] = self.history[:, 1:]
        self.history[:, -1] = np.log(np.maximum(e, 1e-300))
        if t < c.warmup:
            return np.zeros(self.K, dtype=bool)
        full = np.isfinite(self.history).all(-1)
        fire = full & ~self.responding(t) & (self.log_ratio() > math.log(c.factor))
        for k in np.flatnonzero(fire):
            self.alarms.append((int(k), int(t)))
            self.since[k] = t
            self.history[k] = np.nan  # a fresh baseline after the change
        return fire

    def log_ratio(self) -> np.ndarray:
        """(K,) log of (median recent gross miss / median baseline miss); NaN until filled."""
        c = self.config
        return np.median(self.history[:, -c.window:], axis=-1) - np.median(self.history[:, :-c.window], axis=-1)

    def ratio(self) -> np.ndarray:
        return np.exp(self.log_ratio())

    def responding(self, t: int) -> np.ndarray:
        """(K,) True while a network is within `duration` steps of its latest alarm."""
        return (self.since >= 0) & (t - self.since < self.config.duration)

    # --- response -----------------------------------------------------------------------------

    def after_step(self, learner, move, d_theta: np.ndarray, d_A: np.ndarray) -> None:
        """Called by the learner after step 8: detect, and respond where an alarm is on.

        move: the step's Movement; d_theta (K, L) = θ* - θ_s, d_A (K, L, 4) = A* - A_s (zero where
        step 7 taught nothing). The learner's θ and A are changed in place.
        """
        t = learner.t
        self.observe(t, move.u, move.v_gross, learner.metric)
        if not self.config.respond:
            return
        for k in np.flatnonzero(self.responding(t)):
            if self.since[k] == t:
                self.spacing[k] = node_spacing(learner.w[k], learner.metric[k])
            self._transfer(learner, k, t, int(move.winner[k]), d_theta[k], d_A[k], move.u[k])

    def _transfer(self, learner, k, t, s, d_theta, d_A, u) -> None:
        """θ_r += g_r Δθ, A_r += a g_r ΔA for r ≠ s, g_r = γ(τ) exp(-|w_r - w_s|² / 2ρ(τ)²)."""
        c = self.config
        w, m = learner.w[k], learner.metric[k]
        frac = (t - self.since[k]) / c.duration
        gamma = c.strength * (1.0 - frac)
        rho = c.radius * (c.radius_final / c.radius) ** frac * self.spacing[k]
        diff = w - w[s]
        g = gamma * np.exp(np.einsum("ni,ni,i->n", diff, diff, m) * (-0.5 / rho ** 2))
        g[s] = 0.0  # the winner had the book's update already
        if not (np.all(np.isfinite(d_theta)) and np.all(np.isfinite(d_A))):
            return
        learner.theta[k] += g[:, None] * d_theta[None, :]
        if c.a_strength > 0:
            learner.A[k] += (c.a_strength * g)[:, None, None] * d_A[None]
        if c.w_strength > 0 and np.all(np.isfinite(u)):
            # The input map follows a shifted image: the winner's offset u - w_s, averaged over
            # many targets, is how far the image of its cell has moved.
            g[s] = gamma
            w += (c.w_strength / c.strength * g)[:, None] * (u - w[s])[None, :]


def node_spacing(w: np.ndarray, metric: np.ndarray) -> float:
    """Median distance from each node to its nearest other node, in the camera-space metric."""
    wm = w * np.sqrt(metric)
    sq = (wm * wm).sum(-1)
    d2 = sq[:, None] - 2 * wm @ wm.T + sq[None, :]
    np.fill_diagonal(d2, np.inf)
    return float(np.sqrt(np.maximum(np.median(d2.min(axis=1)), 0.0)))
