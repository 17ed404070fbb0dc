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
    θ_r += g_r Δθ,   A_r += a g_r R A_r,   w_r += b g_r (u - w_s),
    g_r = γ(τ) exp(-|w_r - w_s|² / 2ρ(τ)²)   (camera-space metric),
with γ falling linearly from `strength` to 0 and ρ shrinking from `radius` to `radius_final`
typical node spacings, as σ does in the book's schedules. R = ΔA pinv(A_s) is the winner's
change as a linear map of joint space (A_s + ΔA = (I + R) A_s): each node's own inverse Jacobian
changes by the same map rather than by the same matrix, so nodes whose A_r differ from A_s (far
away, or near the base's singularity) change in proportion (`a_transfer`; "increment": ΔA
itself, measured 1.48x against 1.30x 300 steps after the extension). The w term lets the input
map follow an image that moved (a shifted camera): averaged over targets, u - w_s is how far the image of the
winner's cell moved. Unlike re-raising σ' (which pulls neighbours towards the winner's own θ*
and blurs the map; measured: 0.0033 after 300 steps against 0.0015), the increment keeps each
node's own place on the map. The alarm comes about window / 2 steps after the change; at the
alarm the increments of those steps (kept in a ring) are passed on too (`catch_up`), so the
response starts from the change.

**Camera shifts.** A shifted camera moves the images of the targets and of the arm's poses alike,
and at t = 7000 the input map hardly moves any more. Each step the gross move also shows where the
winner's own pose is now seen, v(θ_s) ≈ v_i + pinv(A_s)(θ_s - θ_i) (no extra movement), so its
image moved by δ = v(θ_s) - w_s. Then
    w_r += κ γ'(τ) exp(-|w_r - w_s|² / 2ρ'(τ)²) δ     (γ' from `follow` to 0, ρ' 6 -> 1 spacings)
re-anchors the input map to where the cameras now see the nodes' poses, and the θ increments
above are passed on with weight 1 - κ. (Re-anchoring after an extension would push the map off
the targets; there the θ increments are right.) So everything hangs on κ: 1 for a camera, 0 for
the arm.

**Camera or arm: the epipolar test.** Every image pair the learner sees — a target's u and the end
effector's v_gross, v_final — is the image of one 3-D point in two cameras, so while the cameras
stay put all of them satisfy [x2, y2, 1] F [x1, y1, 1]ᵀ = 0 for one fundamental matrix F. The
learner keeps the last `window + reference` steps' pairs; at an alarm it fits F to the pairs of the
`reference` steps (all from before the change; Hartley's normalised 8-point least squares, rank 2)
and compares the median Sampson distance of the pairs since the change (the last window / 2 steps
before the alarm, and every step after it) with the median of the reference pairs, q. A changed
arm shows its end effector at other places, but still as images of 3-D points: q ≈ 1 (image noise
alone; ~0 for ideal images). A moved or turned camera breaks the geometry: q ≈ 20 with 0.3 px of
noise at 512 px, ~10⁷ without. q ≥ `epipolar_camera` gives κ = 1, q ≤ `epipolar_arm` κ = 0, from
the first step of the response. In between, with too few finite pairs (fewer than 36 in the
reference or 6 since the change), or with `epipolar=False`, κ comes from the older regression:
the winners' offsets u - w_s, summed since the alarm, regress on the summed δ with slope ≈ 1 if
the targets' images moved too and ≈ 0 if only the arm's did; κ = clip(slope, 0, 1)². (A camera
moved exactly along the baseline keeps F and would pass for the arm.) Only camera images enter.

The book's update of the winner is left as it is; when the response ends, the book's rule alone
goes on. Nothing here depends on the lattice, so it serves the neural gas too. What was tried and
did no better is listed in docs/beyond-the-book.md.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..core.checks import ConfigError, number


def _fail(message: str):
    raise ConfigError(message)


def _positive(name, value, integer=False, minimum=None):
    """A relearn setting: > 0, or >= `minimum` if given."""
    return number(f"relearn {name}", value, integer=integer, minimum=minimum, positive=minimum is None)


# How the winner's ΔA reaches node r: as the same linear map of joint space applied to r's own
# A_r ("relative"), or as the same ΔA ("increment").
A_TRANSFERS = ("relative", "increment")
_RCOND = 0.01  # singular values of A_s below this fraction of the largest are left out of R


@dataclasses.dataclass(frozen=True)
class RelearnConfig:
    """Change detection and the fast re-learning response (see the module docstring).

    Detection: `window`, `reference`, `factor`, `warmup`. Response: for `duration` steps after an
    alarm, neighbours get the winner's increments with weight γ(τ) exp(-d² / 2ρ(τ)²):
    γ falls linearly from `strength` to 0, ρ shrinks from `radius` to `radius_final` node
    spacings (as σ does in the book's schedules); ΔA is passed on at `a_strength` times γ.
    If the targets' images moved too (a camera shift, judged by κ), the input map follows the
    image of the winner's own pose instead of θ being corrected: `follow` (times κ and the same
    linear fall) over `follow_radius` → `radius_final` node spacings. `follow=0`: never.
    κ is decided by the epipolar test (`epipolar`): the new image pairs' median Sampson distance
    from the epipolar geometry fitted before the change, over the reference pairs' median, is
    ≥ `epipolar_camera` (a camera moved: κ = 1) or ≤ `epipolar_arm` (the arm changed: κ = 0);
    otherwise, or with `epipolar=False`, the regression gives κ.
    `catch_up`: the alarm comes about window / 2 steps after the change; at the alarm, the
    increments of those steps are passed on too, so the response starts from the change.
    `a_transfer`: ΔA reaches node r as the same relative change of its own A_r, R A_r with
    R = ΔA pinv(A_s) ("relative"), or unchanged ("increment").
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
    follow: float = 1.0
    follow_radius: float = 6.0
    epipolar: bool = True
    epipolar_arm: float = 2.0
    epipolar_camera: float = 4.0
    catch_up: bool = True
    a_transfer: str = "relative"
    respond: bool = True

    def __post_init__(self):
        for name in ("window", "reference", "duration"):
            object.__setattr__(self, name, _positive(name, getattr(self, name), integer=True, minimum=1))
        object.__setattr__(self, "warmup", _positive("warmup", self.warmup, integer=True, minimum=0))
        for name in ("radius", "radius_final", "strength", "factor"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        object.__setattr__(self, "a_strength", _positive("a_strength", self.a_strength, minimum=0))
        object.__setattr__(self, "w_strength", _positive("w_strength", self.w_strength, minimum=0))
        object.__setattr__(self, "follow", _positive("follow", self.follow, minimum=0))
        object.__setattr__(self, "follow_radius", _positive("follow_radius", self.follow_radius))
        if self.a_transfer not in A_TRANSFERS:
            _fail(f"relearn a_transfer must be one of {list(A_TRANSFERS)}, got {self.a_transfer!r}")
        for name in ("epipolar", "catch_up", "respond"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                _fail(f"relearn {name} must be True or False, got {getattr(self, name)!r}")
        for name in ("epipolar_arm", "epipolar_camera"):
            object.__setattr__(self, name, _positive(name, getattr(self, name), minimum=1))
        if self.epipolar_camera < self.epipolar_arm:
            _fail(f"relearn epipolar_camera must be >= epipolar_arm ({self.epipolar_arm}), got {self.epipolar_camera}")
        if self.factor <= 1:
            _fail(f"relearn factor must be > 1 (a rise of the error), got {self.factor}")
        for name in ("strength", "a_strength", "w_strength", "follow"):
            if getattr(self, name) > 1:
                _fail(f"relearn {name} must lie in [0, 1], got {getattr(self, name)}")


class ReLearner:
    """Per-network change detector and response for a learner of K networks.

    alarms: list of (network index, step) for every alarm raised; since (K,) the step of each
    network's latest alarm (-1: none); spacing (K,) the node spacing (camera-space metric) at it;
    kappa (K,) the latest κ; epi_ratio (K,) the epipolar test's q (NaN: none) and verdict (K,)
    its decision (1 camera, -1 arm, 0 none: the regression's κ).
    """

    def __init__(self, config: RelearnConfig, K: int, L: int = 3):
        self.config = config
        self.K = K
        self.history = np.full((K, config.window + config.reference), np.nan)
        self.alarms: list[tuple[int, int]] = []
        self.since = np.full(K, -1, dtype=np.int64)
        self.spacing = np.zeros(K)
        self.sum_offset = np.zeros((K, 4))
        self.sum_moved = np.zeros((K, 4))
        self.kappa = np.zeros(K)
        # The last window + reference steps' image pairs u, v_gross, v_final, as a ring per network.
        self.points = np.full((K, config.window + config.reference, 3, 4), np.nan)
        self.recorded = 0
        # Per network, from its latest alarm: the fundamental matrix fitted to the reference steps'
        # image pairs, their median Sampson distance, and the Sampson distances since the change.
        self.fundamental = np.full((K, 3, 3), np.nan)
        self.epi_scale = np.full(K, np.nan)
        self.epi_recent: list[np.ndarray] = [np.zeros(0) for _ in range(K)]
        self.epi_ratio = np.full(K, np.nan)
        self.verdict = np.zeros(K, dtype=np.int8)  # 1 camera, -1 arm, 0 undecided (regression κ)
        # For `catch_up`: the last window // 2 steps' winners, increments and gross moves, per
        # network a ring over the steps (L: the arm's joints).
        n = max(config.window // 2, 1)
        self.past_winner = np.zeros((K, n), dtype=np.int64)
        self.past_d_theta = np.zeros((K, n, L))
        self.past_d_A = np.zeros((K, n, L, 4))
        self.past_u = np.zeros((K, n, 4))
        self.past_v = np.zeros((K, n, 4))
        self.past_theta = np.zeros((K, n, L))
        self.past_count = 0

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
        c = self.config
        if c.epipolar:
            self.points[:, self.recorded % self.points.shape[1]] = np.stack([move.u, move.v_gross, move.v_final], 1)
            self.recorded += 1
        fired = self.observe(t, move.u, move.v_gross, learner.metric)
        if c.epipolar:
            for k in np.flatnonzero(fired):
                self._fit_epipolar(k)
        if not c.respond:
            return
        for k in np.flatnonzero(self.responding(t)):
            if self.since[k] == t:
                self.spacing[k] = node_spacing(learner.w[k], learner.metric[k])
                self.sum_offset[k] = 0.0
                self.sum_moved[k] = 0.0
            elif c.epipolar and np.isfinite(self.epi_scale[k]):
                pts = self.points[k, (self.recorded - 1) % self.points.shape[1]]
                self.epi_recent[k] = np.concatenate([self.epi_recent[k], self._sampson(k, pts)])
            self._decide(k)
            if self.since[k] == t and c.catch_up:
                # The steps between the change and the alarm, oldest first, as if the response
                # had started at the change.
                n = self.past_winner.shape[1]
                for j in range(min(self.past_count, n), 0, -1):
                    i = (self.past_count - j) % n
                    self._transfer(learner, k, t, int(self.past_winner[k, i]), self.past_d_theta[k, i],
                                   self.past_d_A[k, i], self.past_u[k, i], self.past_v[k, i],
                                   self.past_theta[k, i])
            self._transfer(learner, k, t, int(move.winner[k]), d_theta[k], d_A[k],
                           move.u[k], move.v_gross[k], move.theta_gross[k])
        if c.catch_up:
            self._remember(move, d_theta, d_A)

    def _remember(self, move, d_theta: np.ndarray, d_A: np.ndarray) -> None:
        """Keep this step's winners, increments and gross moves in the ring of the last steps."""
        i = self.past_count % self.past_winner.shape[1]
        self.past_winner[:, i] = move.winner
        self.past_d_theta[:, i] = d_theta
        self.past_d_A[:, i] = d_A
        self.past_u[:, i] = move.u
        self.past_v[:, i] = move.v_gross
        self.past_theta[:, i] = move.theta_gross
        self.past_count += 1

    # --- camera or arm? the epipolar test --------------------------------------------------------

    def _ring(self, k: int, first: int, last: int) -> np.ndarray:
        """Network k's recorded image pairs from `first` to `last` steps ago (1: the latest), (n, 4)."""
        M = self.points.shape[1]
        last = min(last, self.recorded, M)
        idx = (self.recorded - np.arange(first, last + 1)) % M
        pts = self.points[k, idx].reshape(-1, 4)
        return pts[np.isfinite(pts).all(-1)]

    def _fit_epipolar(self, k: int) -> None:
        """At an alarm: fit F to the reference steps' image pairs (all older than the window, so
        from before the change), and measure the Sampson distances of the steps since the change."""
        c = self.config
        self.fundamental[k] = np.nan
        self.epi_scale[k] = np.nan
        self.epi_recent[k] = np.zeros(0)
        ref = self._ring(k, c.window + 1, c.window + c.reference)
        if len(ref) < 4 * 9:
            return  # too few image pairs: the regression alone decides
        F = fit_fundamental(ref[:, :2], ref[:, 2:])
        if F is None:
            return
        self.fundamental[k] = F
        r = sampson_distance(F, ref[:, :2], ref[:, 2:])
        # A floor far below any sensor's noise keeps ideal (noise-free) images from dividing by ~0.
        floor = 1e-9 * float(np.sqrt(np.mean(np.var(ref, axis=0))))
        self.epi_scale[k] = max(float(np.median(r)), floor)
        # The alarm comes about window / 2 steps after the change: those steps' pairs are new.
        self.epi_recent[k] = self._sampson(k, self._ring(k, 1, max(c.window // 2, 1)))

    def _sampson(self, k: int, pts: np.ndarray) -> np.ndarray:
        pts = pts[np.isfinite(pts).all(-1)]
        return sampson_distance(self.fundamental[k], pts[:, :2], pts[:, 2:])

    def _decide(self, k: int) -> None:
        """verdict[k]: 1 if the new image pairs break the old epipolar geometry (a camera moved),
        -1 if they keep it (the arm changed), 0 if undecided or unknown (the regression decides)."""
        c = self.config
        self.verdict[k] = 0
        self.epi_ratio[k] = np.nan
        if not (c.epipolar and np.isfinite(self.epi_scale[k]) and len(self.epi_recent[k]) >= 6):
            return
        q = float(np.median(self.epi_recent[k])) / self.epi_scale[k]
        self.epi_ratio[k] = q
        if q >= c.epipolar_camera:
            self.verdict[k] = 1
        elif q <= c.epipolar_arm:
            self.verdict[k] = -1

    def _transfer(self, learner, k, t, s, d_theta, d_A, u, v_gross, theta_gross) -> None:
        """One step of the response in network k (see the module docstring): winner s, its
        increments d_theta, d_A, the target's image u, and the gross move (theta_gross, seen at v_gross)."""
        c = self.config
        w, m = learner.w[k], learner.metric[k]
        if not (np.all(np.isfinite(d_theta)) and np.all(np.isfinite(d_A)) and np.all(np.isfinite(u))
                and np.all(np.isfinite(v_gross))):
            return
        if not np.all(np.isfinite(learner.A[k, s])):
            return
        tau = t - self.since[k]
        frac = tau / c.duration
        fall = 1.0 - frac
        diff = w - w[s]
        d2 = np.einsum("ni,ni,i->n", diff, diff, m)
        kappa = 0.0
        if c.follow > 0:
            # Where the cameras now see the winner's own pose θ_s: from the gross move, seen at
            # v_i for θ_i, and the image Jacobian that A_s inverts (pinv A_s).
            seen_s = v_gross + np.linalg.pinv(learner.A[k, s]) @ (learner.theta[k, s] - theta_gross)
            moved = seen_s - w[s]
            # Did the targets' images move with it? The winners' offsets u - w_s average to ~0
            # while the map fits the images; after a camera shift they average to the same
            # displacement as the winners' own images. κ = clip(regression of one on the other)².
            self.sum_offset[k] += u - w[s]
            self.sum_moved[k] += moved
            sm = self.sum_moved[k]
            ratio = (self.sum_offset[k] * sm * m).sum() / max((sm * sm * m).sum(), 1e-300)
            kappa = float(np.clip(ratio, 0.0, 1.0)) ** 2
            if self.verdict[k]:
                kappa = 1.0 if self.verdict[k] > 0 else 0.0
            self.kappa[k] = kappa
            rho_f = c.follow_radius * (min(c.radius_final, c.follow_radius) / c.follow_radius) ** frac * self.spacing[k]
            g_f = (c.follow * kappa * fall) * np.exp(d2 * (-0.5 / rho_f ** 2))
            w += g_f[:, None] * moved[None, :]
        rho = c.radius * (c.radius_final / c.radius) ** frac * self.spacing[k]
        g = (c.strength * fall) * np.exp(d2 * (-0.5 / rho ** 2))
        g[s] = 0.0  # the winner had the book's update already
        if kappa < 1:
            learner.theta[k] += ((1.0 - kappa) * g)[:, None] * d_theta[None, :]
        if c.a_strength > 0:
            A = learner.A[k]
            if c.a_transfer == "relative":
                # The winner's change as a linear map of joint space: A_s + ΔA = (I + R) A_s with
                # R = ΔA pinv(A_s) (the part of ΔA in the row space of A_s); each node's own inverse
                # Jacobian gets the same map, R A_r. For a change ΔJ of the image Jacobian,
                # R ≈ -A_s ΔJ: nodes whose A_r differ (e.g. near the base) change in proportion.
                # (A redundant arm's A_s, L × 4 with L > 4, has a 4th singular value near zero:
                # images of 3-D points span 3 dimensions. It is left out of R.)
                R = d_A @ np.linalg.pinv(learner.A[k, s], rcond=_RCOND)
                d_A = np.einsum("lm,nmj->nlj", R, A)
            A += (c.a_strength * g)[:, None, None] * d_A
        if c.w_strength > 0:
            # The input map follows a shifted image: the winner's offset u - w_s, averaged over
            # many targets, is how far the image of its cell has moved.
            g[s] = c.strength * fall
            w += (c.w_strength / c.strength * g)[:, None] * (u - w[s])[None, :]


def fit_fundamental(x1: np.ndarray, x2: np.ndarray) -> np.ndarray | None:
    """Fundamental matrix F (3, 3) with [x2, 1] F [x1, 1]^T ≈ 0 for image pairs x1, x2 (n, 2), n >= 8:
    Hartley's normalised 8-point algorithm (least squares, then rank 2). None if degenerate."""
    def normaliser(x):
        m = x.mean(0)
        d = np.sqrt(((x - m) ** 2).sum(-1)).mean()
        if not d > 0:
            return None
        a = math.sqrt(2) / d
        return np.array([[a, 0, -a * m[0]], [0, a, -a * m[1]], [0, 0, 1]])

    if len(x1) < 8:
        return None
    T1, T2 = normaliser(x1), normaliser(x2)
    if T1 is None or T2 is None:
        return None
    h1 = np.c_[x1, np.ones(len(x1))] @ T1.T
    h2 = np.c_[x2, np.ones(len(x2))] @ T2.T
    design = (h2[:, :, None] * h1[:, None, :]).reshape(-1, 9)
    F = np.linalg.svd(design, full_matrices=False)[2][-1].reshape(3, 3)
    U, S, Vt = np.linalg.svd(F)
    F = (U * np.array([S[0], S[1], 0.0])) @ Vt
    F = T2.T @ F @ T1
    return F / np.linalg.norm(F)


def sampson_distance(F: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """(n,) first-order distance of image pairs x1, x2 (n, 2) from the epipolar geometry F."""
    h1 = np.c_[x1, np.ones(len(x1))]
    h2 = np.c_[x2, np.ones(len(x2))]
    Fx1 = h1 @ F.T
    Ftx2 = h2 @ F
    num = np.einsum("ni,ni->n", h2, Fx1)
    den = Fx1[:, 0] ** 2 + Fx1[:, 1] ** 2 + Ftx2[:, 0] ** 2 + Ftx2[:, 1] ** 2
    return np.abs(num) / np.sqrt(np.maximum(den, 1e-300))


def node_spacing(w: np.ndarray, metric: np.ndarray) -> float:
    """Median distance from each node to its nearest other node, in the camera-space metric."""
    wm = w * np.sqrt(metric)
    sq = (wm * wm).sum(-1)
    d2 = sq[:, None] - 2 * wm @ wm.T + sq[None, :]
    np.fill_diagonal(d2, np.inf)
    return float(np.sqrt(np.maximum(np.median(d2.min(axis=1)), 0.0)))
