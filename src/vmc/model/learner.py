"""The learner: K independent lattices of local linear maps (w_r, θ_r, A_r), trained in lockstep.

`Learner.step` is the 8-step rule of docs/model.md §3, written so that it can be read beside it. Every
array has a leading network axis k (one network per seed), so 8 seeds cost one set of array
operations. Network k draws its training targets from its own generator, so it evolves exactly
as a run with that one seed would.

The learner touches the world only through `World.look` (camera images of a target) and
`World.move` (command joint angles, see the end effector): no 3-D positions, segment lengths or
camera poses enter learning.
"""

from __future__ import annotations

import dataclasses
import functools
import os

import numpy as np

from .config import Config
from .guards import guard, guarded_dv2, redrawn, trust_region
from .initial import initial_state
from .lattice import lattice_coordinates, neighbourhood, squared_lattice_distances
from ..beyond.neural_gas import NeuralGas
from ..beyond.rapid import RapidLearning
from ..beyond.relearn import ReLearner
from ..core.threads import one_blas_thread
from .redundant import NullSpaceResolver, midrange
from ..world.render_geometry import neutral_pose
from ..world.world import World


_KERNEL = None  # vmc.model.kernel once imported (it imports numba: only when a learner first steps), False if missing


def compiled_kernel():
    """The compiled kernel module vmc.model.kernel (importing numba once), or None where numba is not installed."""
    global _KERNEL
    if _KERNEL is None:
        try:
            from . import kernel as module
        except ImportError:
            module = False
        _KERNEL = module
    return _KERNEL or None


class DivergenceError(RuntimeError):
    """Raised by `Learner.check` when networks have diverged; names the seeds and steps."""

    def __init__(self, seeds: list[int], steps: list[int]):
        self.seeds, self.steps = seeds, steps
        where = ", ".join(f"seed {s} at step {t}" for s, t in zip(seeds, steps))
        super().__init__(f"learning diverged ({where}): an estimate of A or θ became non-finite or "
                         f"exploded; those networks stopped learning (Reset starts afresh)")


@dataclasses.dataclass
class Movement:
    """One positioning movement per network (the last learning step, for pictures and the app).

    Shapes: target (K, 3) [ground truth, never used for learning], u, v_gross, v_final (K, 4),
    winner (K,), theta_gross, theta_final (K, L).
    """

    target: np.ndarray
    u: np.ndarray
    winner: np.ndarray
    theta_gross: np.ndarray
    v_gross: np.ndarray
    theta_final: np.ndarray
    v_final: np.ndarray


@dataclasses.dataclass
class Positioning:
    """The result of positioning without learning, for K networks and M targets each.

    winner (K, M); thetas (k + 1, K, M, L): the gross move then each corrective move;
    seen (k + 1, K, M, 4): where the cameras saw the end effector after each move.
    """

    winner: np.ndarray
    thetas: np.ndarray
    seen: np.ndarray


_SCORE_BLOCK = 1 << 24  # scores (8 bytes each) per block in `winners`: 128 MB


def winners(w: np.ndarray, u: np.ndarray, metric: np.ndarray | None = None) -> np.ndarray:
    """s = argmin_r |w_r - u|_M for each network: w (K, N, 4), u (K, M, 4) -> (K, M).

    `metric` (K, 4) holds the diagonal weights of the distance (None: Euclidean).
    """
    wm = w if metric is None else w * metric[:, None, :]
    # |w - u|² = |w|² - 2 u·w + |u|² (weighted); the last term does not change the argmin.
    # In blocks of targets, so that a large evaluation (K × M × N scores) stays small in memory.
    norms = (wm * w).sum(-1)[:, None, :]
    wmT = np.ascontiguousarray(np.swapaxes(wm, 1, 2))  # contiguous: one BLAS product per network
    M = u.shape[1]
    block = max(1, _SCORE_BLOCK // max(1, w.shape[0] * w.shape[1]))
    if M <= block:
        return (norms - 2.0 * (u @ wmT)).argmin(-1)
    return np.concatenate([(norms - 2.0 * (u[:, i:i + block] @ wmT)).argmin(-1) for i in range(0, M, block)], axis=1)


def position(w, theta, A, u, move, corrections: int = 1, metric=None) -> Positioning:
    """Reach for targets seen at u (K, M, 4) with the learned maps, without learning.

    Gross move θ = θ_s + A_s (u - w_s), then `corrections` corrective moves θ += A_s (u - v),
    each with the same winner s. `move` maps joint angles (..., L) to what the cameras see (..., 4).
    """
    if corrections < 0:
        raise ValueError(f"corrections must be >= 0, got {corrections}")
    s = winners(w, u, metric)
    k = np.arange(w.shape[0])[:, None]
    A_s = A[k, s]  # (K, M, L, 4)
    th = theta[k, s] + (A_s @ (u - w[k, s])[..., None])[..., 0]
    thetas, seen = [th], [move(th)]
    for _ in range(corrections):
        v = seen[-1]
        # Where the cameras did not see the end effector, there is nothing to correct by.
        step = np.where(np.isfinite(v).all(-1, keepdims=True), (A_s @ (u - v)[..., None])[..., 0], 0.0)
        th = th + step
        thetas.append(th)
        seen.append(move(th))
    return Positioning(s, np.stack(thetas), np.stack(seen))


class Learner:
    """K networks (one per seed in `config.seeds`), their world, and the learning rule.

    State (all float64): w (K, N, 4), theta (K, N, L), A (K, N, L, 4); t the number of learning
    steps taken; guard_count (K,) how often |Δv| was too small for the A update (step 7);
    unseen_count (K,) the steps with a move the cameras did not see, redrawn_count (K,) the targets
    drawn again because a camera did not see them (docs/model.md §3); pose (K, L) the joint angles
    each network's arm stands at (its last move; the neutral pose before the first).
    """

    def __init__(self, config: Config = Config(), world: World | None = None, *, initial: bool = True):
        """`initial=False` skips drawing the initial state (zeros instead), for a learner whose
        state is about to be filled in (vmc.io.maps.load_learner)."""
        self.config = config
        self.world = world if world is not None else World.from_config(config)
        one_blas_thread()  # small matrices: extra BLAS threads only cost (vmc.core.threads)
        self.K = len(config.seeds)
        self.N = config.n_nodes
        self.L = self.world.arm.n_joints
        self.coords = lattice_coordinates(config.lattice_shape)
        self._k = np.arange(self.K)
        self._rates, self._scales = np.empty((2, 1)), np.empty((2, 1))
        self._d2 = squared_lattice_distances(config.lattice_shape)
        streams = [np.random.SeedSequence(seed).spawn(3) for seed in config.seeds]
        init_rngs = [np.random.default_rng(s[0]) for s in streams]
        self.train_rngs = [np.random.default_rng(s[1]) for s in streams]
        self.eval_rngs = [np.random.default_rng(s[2]) for s in streams]
        self.t = 0
        self.guard_count = np.zeros(self.K, dtype=np.int64)
        self.unseen_count = np.zeros(self.K, dtype=np.int64)
        self.redrawn_count = np.zeros(self.K, dtype=np.int64)
        self.pose = np.tile(neutral_pose(self.world.arm), (self.K, 1))
        self.diverged_at = np.full(self.K, -1, dtype=np.int64)  # step of divergence, -1 if none
        self.last: Movement | None = None
        if initial:
            self.w, self.theta, self.A, self.metric = initial_state(config, self.world, init_rngs)
        else:
            self.metric = np.ones((self.K, 4))
            self.w, self.theta, self.A = np.zeros((self.K, self.N, 4)), np.zeros((self.K, self.N, self.L)), \
                np.zeros((self.K, self.N, self.L, 4))
        # Redundant arm (L > 3): the learned null-space corrections of vmc.model.redundant, if enabled.
        self.redundancy = None
        # Rapid learning (vmc.beyond.rapid): a head start, replays and a self-model, if configured.
        self.rapid = None
        if config.rapid is not None:
            self.config = config.replace(schedules=config.rapid.schedules(config.schedules))
            self.rapid = RapidLearning(config.rapid, self.K, self.N, self.L, config.seeds)
        # Beyond the book: the neural-gas input map and fast re-learning, if configured.
        self.gas = NeuralGas(config.gas, self.N, self.config.schedules.eps.t_max) if config.input_map == "gas" else None
        self.relearn = ReLearner(config.relearn, self.K, self.L) if config.relearn is not None else None
        if config.null_space == "learned" and self.L > len(config.lattice_shape):
            self.redundancy = NullSpaceResolver(
                self.K, self.N, self.L, 4, len(config.lattice_shape), midrange(self.world.arm.lower, self.world.arm.upper),
                self.metric, config.null_space_gain, config.midrange_gain, config.null_space_explore,
                self.world.move, [np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(3,)))
                                  for seed in config.seeds])

    # --- the learning rule (docs/model.md §3) -----------------------------------------------------

    def step(self, n: int = 1, kernel: bool | None = None) -> None:
        """Take `n` learning steps (trial movements) in every network.

        kernel: None takes them in compiled code (vmc.model.kernel, the same rule) when it covers this
        learner (`kernel_reason` is None), False always with the NumPy rule below (the reference),
        True insists on the compiled kernel (RuntimeError naming what it does not cover).
        """
        if n > 0 and self._kernel_covers(kernel):
            self.last = Movement(*compiled_kernel().learn_steps(self, n))
            self.t += n
            self._stand(self.last)
            return
        for _ in range(n):
            self._step()

    @property
    def kernel_reason(self) -> str | None:
        """Why `step` uses the NumPy rule rather than the compiled kernel; None if it uses the kernel."""
        if self.gas is not None:
            return "the neural-gas input map is not compiled"
        if self.relearn is not None:
            return "fast re-learning is not compiled"
        if self.rapid is not None and not self.rapid.compiled(self):
            return "rapid learning's pose memory is not compiled (it is where the self-model is off)"
        if not all(type(g) is np.random.Generator for g in self.train_rngs):
            return "the training targets come from custom generators"
        if not all(a.flags.c_contiguous for a in (self.w, self.theta, self.A)) or (
                self.redundancy is not None and not self.redundancy.B.flags.c_contiguous):
            return "the state arrays are not contiguous"
        return self._world_kernel_reason()

    def _world_kernel_reason(self) -> str | None:
        """Why positioning (evaluation) cannot run compiled; None if it can."""
        if os.environ.get("VMC_KERNEL", "1") == "0":
            return "VMC_KERNEL=0 is set"
        if type(self.world) is not World or self.world.sensors is not None:
            return "only the ideal cameras of vmc.world.world.World are compiled"
        if self.world.arm.coupling is not None:  # the compiled chain takes one angle per joint
            return "an arm with mimic joints is not compiled"
        if compiled_kernel() is None:
            return "numba is not installed (pip install 'vmc[fast]')"
        return None

    def _kernel_covers(self, kernel: bool | None) -> bool:
        if kernel is False:
            return False
        reason = self.kernel_reason
        if reason is not None and kernel:
            raise RuntimeError(f"the compiled kernel does not cover this learner: {reason}")
        return reason is None

    def learn_at(self, target_xyz) -> None:
        """One learning step with the target placed at `target_xyz` (3,) or (K, 3) instead of drawn.

        For a person placing targets by hand (the app's "learn while reaching"); the learner
        still sees only the target's camera image. The training generators are not advanced.
        """
        x = np.broadcast_to(np.asarray(target_xyz, dtype=float), (self.K, 3))
        if not np.all(np.isfinite(x)):
            raise ValueError(f"target must be finite, got {np.asarray(target_xyz).tolist()}")
        if self._kernel_covers(None):
            self.last = Movement(*compiled_kernel().learn_steps(self, 1, x.copy()))
            self.t += 1
            self._stand(self.last)
        else:
            self._step(x.copy())

    def _step(self, x: np.ndarray | None = None) -> None:
        k, m, world = self._k, self.metric, self.world  # m: the camera-space metric M (K, 4)
        if self.rapid is not None:
            self.rapid.before_step(self)  # beyond the book (vmc.beyond.rapid): the self-model's fits due
        # 1. A random target in the work space (per network, from its own generator).
        # 2. The cameras see it: u = (u1, u2), the arm standing where its last move left it. A target
        #    a camera does not see (the arm hides it) is drawn again (docs/model.md §3).
        if x is None:
            x, u = redrawn(self, self.config.workspace.sample_each(self.train_rngs))
        else:
            u = world.look(x, pose=self.pose)
        looked = np.isfinite(u).all(-1)  # False only where no target was seen at all: no step there
        # 3. Winner s = argmin_r |w_r - u|.
        diff = u[:, None, :] - self.w  # (K, N, 4), reused in step 6
        dist2 = ((diff * diff) @ m[:, :, None])[..., 0]
        s = dist2.argmin(-1)
        w_s, theta_s, A_s = self.w[k, s], self.theta[k, s], self.A[k, s]
        # 4. Gross move θ_i = θ_s + A_s (u - w_s); the cameras see the end effector at v_i.
        theta_i = theta_s + (A_s @ (u - w_s)[..., None])[..., 0]
        v_i = world.move(theta_i)
        # 5. Corrective move θ_f = θ_i + A_s (u - v_i); the cameras see it at v_f.
        d_theta = (A_s @ (u - v_i)[..., None])[..., 0]
        theta_f = theta_i + d_theta
        v_f = world.move(theta_f)
        # 6. Input map w_r += ε h_rs (u - w_r). The neighbourhoods ε h_rs (and ε' h'_rs of step 8)
        #    now; the maps move together at the end, so that a step that diverges changes nothing.
        h, h_out = self._neighbourhoods(s, dist2)
        # 7. θ* = θ_s + δ1 A_s (u - v_i),  A* = A_s + δ2 A_s (u - v_f) Δvᵀ,  δ1 = 1, δ2 = 1/|Δv|²,
        #    Δv = v_f - v_i (Δvᵀ and |Δv|² in the metric M: (M Δv)ᵀ and Δvᵀ M Δv).
        dv = v_f - v_i
        m_dv = dv * m
        dv2 = (m_dv * dv).sum(-1)
        theta_star = theta_s + trust_region(d_theta, self.config.max_theta_step)  # δ1 A_s (u - v_i), bounded
        residual = (A_s @ (u - v_f)[..., None])[..., 0] / guarded_dv2(dv2, self.config.min_delta_v)[:, None]  # δ2 A_s (u - v_f)
        A_star = A_s + residual[..., None] * m_dv[:, None, :]
        # The guards (vmc.model.guards): what the cameras could not teach, or what diverged, stays out.
        theta_star, A_star, h, h_theta, h_out = guard(self, dv2, theta_s, A_s, theta_star, A_star, h, h_out, v_i, looked)
        if self.redundancy is not None:
            # Redundant arm: null-space corrections of θ* and A* (vmc.model.redundant). Networks masked
            # out by the guard get zero weight in step 8, so what this does to theirs is unused.
            theta_star, A_star = self.redundancy.adjust(s, theta_star, A_star, theta_i, v_i, theta_f, v_f)
        # (6.) The input map moves.
        if not looked.all():
            diff[~looked] = 0.0
        diff *= h[..., None]
        self.w += diff
        # 8. θ_r += ε' h'_rs (θ* - θ_r),  A_r += ε' h'_rs (A* - A_r).
        self.theta += h_theta[..., None] * (theta_star[:, None, :] - self.theta)
        self.A += h_out[..., None, None] * (A_star[:, None] - self.A)
        if self.redundancy is not None:
            self.redundancy.learn(h_out)
        move = Movement(x, u, s, theta_i, v_i, theta_f, v_f)
        if self.relearn is not None:
            # Beyond the book (vmc.beyond.relearn): watch the gross misses; after a change, pass the
            # winner's increments θ* - θ_s and A* - A_s on to its neighbours for a while.
            self.relearn.after_step(self, move, theta_star - theta_s, A_star - A_s)
        if self.rapid is not None:
            # Beyond the book (vmc.beyond.rapid): replayed targets, and the nodes' θ_r and A_r onto the
            # self-model (h_θ: how far step 8 moved each node's).
            self.rapid.after_step(self, move, h_theta)
        self.t += 1
        self.last = move
        self._stand(move)

    def _stand(self, move: Movement) -> None:
        """The arm stays where the step's last move took it: θ_f, or θ_i where no correction was made."""
        for theta in (move.theta_gross, move.theta_final):
            moved = np.isfinite(theta).all(-1)
            self.pose[moved] = theta[moved]

    @property
    def diverged(self) -> np.ndarray:
        """(K,) True for networks that diverged; they no longer learn (their state is frozen)."""
        return self.diverged_at >= 0

    @property
    def _any_diverged(self) -> bool:
        return bool(self.diverged_at.max() >= 0)

    def _neighbourhoods(self, s: np.ndarray, dist2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """ε h_rs and ε' h'_rs (K, N) for winners s (K,): both Gaussians of step 6 and 8 in one exp.

        With the neural gas, neighbourhoods by distance rank in camera space (dist2 (K, N)) instead.
        """
        sch, t = self.config.schedules, float(self.t)
        if self.gas is not None:
            return self.gas.neighbourhoods(dist2, t, sch)
        sigma, sigma_out = sch.sigma(t), sch.sigma_out(t)
        if sigma <= 0 or sigma_out <= 0:  # σ = 0: no cooperation (1 at s, 0 elsewhere)
            d2 = self._d2[s]
            return neighbourhood(d2, sigma) * sch.eps(t), neighbourhood(d2, sigma_out) * sch.eps_out(t)
        rates, scales = self._rates, self._scales  # (2, 1) each, filled in place (cheaper)
        rates[0, 0], rates[1, 0] = -0.5 / (sigma * sigma), -0.5 / (sigma_out * sigma_out)
        scales[0, 0], scales[1, 0] = sch.eps(t), sch.eps_out(t)
        h = np.exp(self._d2[s][:, None, :] * rates)  # (K, 2, N)
        h *= scales
        return h[:, 0], h[:, 1]

    def check(self) -> None:
        """Raise DivergenceError if any network has diverged."""
        if self._any_diverged:
            idx = np.flatnonzero(self.diverged)
            raise DivergenceError([self.config.seeds[i] for i in idx], self.diverged_at[idx].tolist())

    # --- using the learned maps ---------------------------------------------------------------

    def position(self, u: np.ndarray, corrections: int = 1) -> Positioning:
        """Position for targets seen at u, (K, M, 4) or (M, 4) for every network, no learning."""
        u = np.asarray(u, dtype=float)
        if u.ndim == 2:
            u = np.broadcast_to(u, (self.K,) + u.shape)
        if u.size >= 256 and corrections >= 0 and self._world_kernel_reason() is None:  # many: compiled
            return Positioning(*compiled_kernel().position(self, u, corrections)[0])
        return position(self.w, self.theta, self.A, u, functools.partial(self.world.move, measure=True),
                        corrections, self.metric)

    def reach(self, target_xyz, corrections: int = 1, network: int = 0) -> dict:
        """Reach one 3-D target with network `network`: joint angles and errors of each move.

        The target's 3-D position is used only to make its camera image and to measure the error.
        """
        x = np.asarray(target_xyz, dtype=float).reshape(1, 3)
        u = self.world.look(x, network=network, measure=True, pose=self.pose[network:network + 1])
        if not np.all(np.isfinite(u)):
            raise ValueError(f"target {x[0].tolist()} is not seen by both cameras")
        k = slice(network, network + 1)
        p = position(self.w[k], self.theta[k], self.A[k], u[None],
                     functools.partial(self.world.move, network=network, measure=True), corrections, self.metric[k])
        thetas = p.thetas[:, 0, 0]
        ends = self.world.arm.forward(thetas)
        return {
            "winner": int(p.winner[0, 0]),
            "thetas": thetas,
            "positions": ends,
            "errors": np.linalg.norm(ends - x, axis=-1),
            "inside_workspace": bool(self.config.workspace.contains(x)[0]),
        }

    # --- changes to the world -------------------------------------------------------------------

    def extend_last_segment(self, d: float | None = None) -> None:
        self.world.extend_last_segment(self.config.extension if d is None else d)

    def restore_segment(self) -> None:
        self.world.restore_segment()

    @property
    def extended(self) -> bool:
        return self.world.extended

    def schedule_values(self) -> dict[str, float]:
        return self.config.schedules.at(self.t)

    def set_schedules(self, schedules) -> None:
        """Replace the schedules of a running learner (the clock t keeps running)."""
        self.config = dataclasses.replace(self.config, schedules=schedules)
