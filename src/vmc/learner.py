"""The learner: K independent lattices of local linear maps (w_r, θ_r, A_r), trained in lockstep.

`Learner.step` is the 8-step rule of SPEC.md §3, written so that it can be read beside it. Every
array has a leading network axis k (one network per seed), so 8 seeds cost one set of array
operations. Network k draws its training targets from its own generator, so it evolves exactly
as a run with that one seed would.

The learner touches the world only through `World.look` (camera images of a target) and
`World.move` (command joint angles, see the end effector): no 3-D positions, segment lengths or
camera poses enter learning.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .config import Config, ConfigError
from .lattice import lattice_coordinates, neighbourhood, squared_lattice_distances
from .world import World


class DivergenceError(RuntimeError):
    """A network's state became non-finite or exploded; learning stopped at `step`."""

    def __init__(self, step: int, networks: list[int], what: str):
        self.step, self.networks = step, networks
        super().__init__(f"learning diverged at step {step} in network(s) {networks}: {what}")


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


def winners(w: np.ndarray, u: np.ndarray) -> np.ndarray:
    """s = argmin_r |w_r - u| for each network: w (K, N, 4), u (K, M, 4) -> (K, M)."""
    # |w - u|² = |w|² - 2 u·w + |u|²; the last term does not change the argmin.
    score = (w * w).sum(-1)[:, None, :] - 2.0 * (u @ np.swapaxes(w, 1, 2))
    return score.argmin(-1)


def position(w, theta, A, u, move, corrections: int = 1) -> Positioning:
    """Reach for targets seen at u (K, M, 4) with the learned maps, without learning.

    Gross move θ = θ_s + A_s (u - w_s), then `corrections` corrective moves θ += A_s (u - v),
    each with the same winner s. `move` maps joint angles (..., L) to what the cameras see (..., 4).
    """
    if corrections < 0:
        raise ValueError(f"corrections must be >= 0, got {corrections}")
    s = winners(w, u)
    k = np.arange(w.shape[0])[:, None]
    A_s = A[k, s]  # (K, M, L, 4)
    th = theta[k, s] + (A_s @ (u - w[k, s])[..., None])[..., 0]
    thetas, seen = [th], [move(th)]
    for _ in range(corrections):
        th = th + (A_s @ (u - seen[-1])[..., None])[..., 0]
        thetas.append(th)
        seen.append(move(th))
    return Positioning(s, np.stack(thetas), np.stack(seen))


class Learner:
    """K networks (one per seed in `config.seeds`), their world, and the learning rule.

    State (all float64): w (K, N, 4), theta (K, N, L), A (K, N, L, 4); t the number of learning
    steps taken; guard_count (K,) how often |Δv| was too small for the A update (step 7).
    """

    def __init__(self, config: Config = Config(), world: World | None = None):
        self.config = config
        self.world = world if world is not None else World.from_config(config)
        self.K = len(config.seeds)
        self.N = config.n_nodes
        self.L = self.world.arm.n_joints
        self.coords = lattice_coordinates(config.lattice_shape)
        self._k = np.arange(self.K)
        self._d2 = squared_lattice_distances(config.lattice_shape)
        streams = [np.random.SeedSequence(seed).spawn(3) for seed in config.seeds]
        init_rngs = [np.random.default_rng(s[0]) for s in streams]
        self.train_rngs = [np.random.default_rng(s[1]) for s in streams]
        self.eval_rngs = [np.random.default_rng(s[2]) for s in streams]
        self.t = 0
        self.guard_count = np.zeros(self.K, dtype=np.int64)
        self.unseen_count = np.zeros(self.K, dtype=np.int64)
        self.last: Movement | None = None
        self.w, self.theta, self.A = self._initial_state(init_rngs)

    # --- initial state ----------------------------------------------------------------------

    def image_box(self, u_targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounding box in camera space (4,) of where presented targets were seen."""
        return np.nanmin(u_targets, axis=0), np.nanmax(u_targets, axis=0)

    def _initial_state(self, rngs):
        init = self.config.init
        arm = self.world.arm
        low = np.where(np.isfinite(arm.lower), arm.lower, -np.pi)
        high = np.where(np.isfinite(arm.upper), arm.upper, np.pi)
        if init.theta_low is not None:
            low = np.asarray(init.theta_low, dtype=float)
        if init.theta_high is not None:
            high = np.asarray(init.theta_high, dtype=float)
        if low.shape != (self.L,) or high.shape != (self.L,) or np.any(high < low):
            raise ConfigError(f"init theta_low/theta_high must be {self.L} values with low <= high")
        if init.theta_low is None and init.theta_high is None and not arm.prismatic[0]:
            # "θ_r random, such that the end effector is in front of the robot": the base joint
            # faces the work space's half. With a one-way elbow this puts every node on one branch
            # (turned round by π, a bent-back arm reaches the same points on the other branch).
            low[0], high[0] = max(low[0], -np.pi / 2), min(high[0], np.pi / 2)
        w, theta, A = [], [], []
        for rng in rngs:
            # What the cameras see of the work space: the images of presented targets.
            seen_targets = self.world.look(self.config.workspace.sample(rng, 2000))
            box_lo, box_hi = self.image_box(seen_targets)
            w.append(box_lo + rng.random((self.N, 4)) * (box_hi - box_lo))
            theta.append(self._sample_poses(rng, low, high, seen_targets, init.kind))
            A.append(rng.uniform(-init.a_scale, init.a_scale, (self.N, self.L, 4)))
        return np.array(w), np.array(theta), np.array(A)

    def _sample_poses(self, rng, low, high, seen_targets, kind, batch=4096, tries=400):
        """Random poses within [low, high] that the cameras accept.

        "workspace": the end effector is seen where targets are seen: its image lies within the
        typical target spacing of some presented target's image (two views pin down a 3-D point,
        so this means "inside the work space" without knowing where the cameras are).
        "book": the end effector is seen by both cameras at all.
        """
        targets = seen_targets[np.all(np.isfinite(seen_targets), axis=-1)]
        t2 = (targets * targets).sum(-1)
        if kind == "workspace":
            # Nearest-neighbour distances among the target images set the acceptance radius.
            d2 = t2[:, None] - 2 * targets @ targets.T + t2[None, :]
            np.fill_diagonal(d2, np.inf)
            radius2 = np.quantile(d2.min(axis=1), 0.9)
        found, count = [], 0
        for _ in range(tries):
            th = low + rng.random((batch, self.L)) * (high - low)
            v = self.world.move(th)
            ok = np.all(np.isfinite(v), axis=-1)
            if kind == "workspace":
                vv = np.where(ok[:, None], v, 0.0)
                near = ((vv * vv).sum(-1)[:, None] - 2 * vv @ targets.T + t2[None, :]).min(axis=1)
                ok &= near <= radius2
            found.append(th[ok])
            count += int(ok.sum())
            if count >= self.N:
                return np.concatenate(found)[: self.N]
        raise ConfigError(
            f"init: in {tries * batch} random poses the cameras saw the end effector inside the work "
            f"space only {count} times (need {self.N}); can the arm reach the work space?"
        )

    # --- the learning rule (SPEC.md §3) -----------------------------------------------------

    def step(self, n: int = 1) -> None:
        """Take `n` learning steps (trial movements) in every network."""
        for _ in range(n):
            self._step()

    def _step(self) -> None:
        cfg, world = self.config, self.world
        sch = cfg.schedules
        t = float(self.t)
        k = self._k
        w, theta, A = self.w, self.theta, self.A

        # 1. A random target in the work space (per network, from its own generator).
        x = cfg.workspace.sample_each(self.train_rngs)
        # 2. The cameras see it.
        u = world.look(x)
        # 3. Winner s = argmin_r |w_r - u|.
        diff = u[:, None, :] - w  # (K, N, 4), reused in step 6
        s = np.einsum("kni,kni->kn", diff, diff).argmin(-1)
        w_s, theta_s, A_s = w[k, s], theta[k, s], A[k, s]
        # 4. Gross move θ_i = θ_s + A_s (u - w_s).
        theta_i = theta_s + np.einsum("kli,ki->kl", A_s, u - w_s)
        v_i = world.move(theta_i)
        # 5. Corrective move θ_f = θ_i + A_s (u - v_i).
        d_theta = np.einsum("kli,ki->kl", A_s, u - v_i)
        theta_f = theta_i + d_theta
        v_f = world.move(theta_f)
        # 6. Input map w_r += ε h_rs (u - w_r).
        d2 = self._d2[s]
        diff *= (sch.eps(t) * neighbourhood(d2, sch.sigma(t)))[..., None]
        w += diff
        # 7. θ* = θ_s + δ1 A_s (u - v_i),  A* = A_s + δ2 A_s (u - v_f) Δvᵀ,  δ1 = 1, δ2 = 1/|Δv|².
        dv = v_f - v_i
        dv2 = np.einsum("ki,ki->k", dv, dv)
        theta_star = theta_s + d_theta
        a_ok = dv2 >= cfg.min_delta_v ** 2  # False also where the cameras did not see (NaN)
        if a_ok.all():
            step_A = np.einsum("kli,ki->kl", A_s, u - v_f) / dv2[:, None]
            A_star = A_s + step_A[..., None] * dv[:, None, :]
            seen = a_ok
        else:
            seen = np.isfinite(dv2)  # an unseen end effector teaches nothing
            self.guard_count += seen & ~a_ok
            self.unseen_count += ~seen
            safe = np.where(a_ok, dv2, 1.0)
            step_A = np.einsum("kli,ki->kl", A_s, np.where(a_ok[:, None], u - v_f, 0.0)) / safe[:, None]
            A_star = A_s + step_A[..., None] * np.where(a_ok[:, None], dv, 0.0)[:, None, :]
            theta_star = np.where(seen[:, None], theta_star, theta_s)
        # 8. θ_r += ε' h'_rs (θ* - θ_r),  A_r += ε' h'_rs (A* - A_r).
        h_out = neighbourhood(d2, sch.sigma_out(t))
        h_out *= sch.eps_out(t)
        if seen is not a_ok:
            h_theta = h_out * seen[:, None]
            h_out = h_out * a_ok[:, None]
        else:
            h_theta = h_out
        theta += h_theta[..., None] * (theta_star[:, None, :] - theta)
        A += h_out[..., None, None] * (A_star[:, None] - A)

        self.t += 1
        self.last = Movement(x, u, s, theta_i, v_i, theta_f, v_f)

    # --- using the learned maps ---------------------------------------------------------------

    def position(self, u: np.ndarray, corrections: int = 1) -> Positioning:
        """Position for targets seen at u, (K, M, 4) or (M, 4) for every network, no learning."""
        u = np.asarray(u, dtype=float)
        if u.ndim == 2:
            u = np.broadcast_to(u, (self.K,) + u.shape)
        return position(self.w, self.theta, self.A, u, self.world.move, corrections)

    def reach(self, target_xyz, corrections: int = 1, network: int = 0) -> dict:
        """Reach one 3-D target with network `network`: joint angles and errors of each move.

        The target's 3-D position is used only to make its camera image and to measure the error.
        """
        x = np.asarray(target_xyz, dtype=float).reshape(1, 3)
        u = self.world.look(x)
        if not np.all(np.isfinite(u)):
            raise ValueError(f"target {x[0].tolist()} is not seen by both cameras")
        k = slice(network, network + 1)
        p = position(self.w[k], self.theta[k], self.A[k], u[None], self.world.move, corrections)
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
