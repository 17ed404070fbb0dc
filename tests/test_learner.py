"""The learning rule, step by step, and the learner's guarantees (seeds, guard, divergence)."""

import math

import numpy as np
import pytest

from vmc import Config, DivergenceError, InitConfig, Learner, Schedule, Schedules, WorkSpace, positioning_error
from vmc.world.world import World


class FixedRng:
    """Stands in for a training generator: hands out the given uniform numbers."""

    def __init__(self, *draws):
        self.draws = list(draws)

    def random(self, n):
        return np.asarray(self.draws.pop(0), dtype=float).reshape(n)


class LinearWorld(World):
    """Cameras that see (x, y, z, 0) and an arm whose end effector is seen at (θ1, θ2, θ3, 0)."""

    P = np.vstack([np.eye(3), np.zeros((1, 3))])

    def look(self, points, network=None, measure=False, pose=None):  # (where the arm stands does not matter here)
        return np.asarray(points) @ self.P.T

    def move(self, theta, network=None, measure=False):
        return np.asarray(theta) @ self.P.T


def constant(value, name):
    return Schedule(value, value, 10_000, name)


def test_one_step_by_hand():
    config = Config(
        lattice_shape=(2, 1, 1), workspace=WorkSpace((0, 0, 0), (0.5, 0.5, 0.2)),
        schedules=Schedules(constant(0.5, "eps"), constant(0.5, "eps_out"), constant(1.0, "sigma"),
                            constant(0.0, "sigma_out")),
        init=InitConfig(kind="book"), metric="euclidean", max_theta_step=None)
    base = World.from_config(config)
    learner = Learner(config, LinearWorld(base.arm, base.cameras, base.workspace))
    learner.w[0] = [[0, 0, 0, 0], [1, 0, 0, 0]]
    learner.theta[0] = 0.0
    learner.A[0] = 0.5 * LinearWorld.P.T  # half the true inverse
    learner.train_rngs = [FixedRng([0.4, 0, 0])]  # target x = (0.2, 0, 0), seen at u = (0.2, 0, 0, 0)

    learner.step()

    m = learner.last
    assert m.winner.tolist() == [0]
    np.testing.assert_allclose(m.theta_gross, [[0.1, 0, 0]])    # θ_s + A_s (u - w_s)
    np.testing.assert_allclose(m.theta_final, [[0.15, 0, 0]])   # θ_i + A_s (u - v_i)
    # θ* = θ_s + A_s (u - v_i) = (0.05, 0, 0); A* = A_s + A_s (u - v_f) Δvᵀ / |Δv|² puts 1 at [0, 0].
    np.testing.assert_allclose(learner.theta[0, 0], [0.025, 0, 0])     # ε' = 0.5 of the way
    expected_A = 0.5 * LinearWorld.P.T
    expected_A[0, 0] = 0.75
    np.testing.assert_allclose(learner.A[0, 0], expected_A)
    # σ' = 0: the neighbour's outputs are untouched.
    np.testing.assert_array_equal(learner.theta[0, 1], 0.0)
    np.testing.assert_allclose(learner.A[0, 1], 0.5 * LinearWorld.P.T)
    # Input map: the winner moves half-way to u, the neighbour (|r - s| = 1, σ = 1) by ε e^(-1/2).
    np.testing.assert_allclose(learner.w[0, 0], [0.1, 0, 0, 0])
    np.testing.assert_allclose(learner.w[0, 1], [1 + 0.5 * math.exp(-0.5) * (0.2 - 1), 0, 0, 0])
    assert learner.t == 1 and learner.guard_count.tolist() == [0]


@pytest.mark.parametrize("config", [Config(seeds=(4, 5)), Config.book(seeds=(4, 5))],
                         ids=["default", "book"])
def test_each_step_matches_the_rule(config):
    """On the real arm and cameras, every array changes as docs/model.md §3 says, for K networks."""
    learner = Learner(config.replace(lattice_shape=(4, 3, 2)))
    learner.step(50)
    for _ in range(5):
        w, theta, A, t = learner.w.copy(), learner.theta.copy(), learner.A.copy(), learner.t
        learner.step()
        m = learner.last
        sch = config.schedules
        for k in range(learner.K):
            s, u, M = m.winner[k], m.u[k], learner.metric[k]
            assert s == np.argmin((((w[k] - u) ** 2) * M).sum(-1))
            np.testing.assert_allclose(m.theta_gross[k], theta[k, s] + A[k, s] @ (u - w[k, s]))
            np.testing.assert_allclose(m.v_gross[k], learner.world.move(m.theta_gross[k]))
            np.testing.assert_allclose(m.theta_final[k], m.theta_gross[k] + A[k, s] @ (u - m.v_gross[k]))
            step = A[k, s] @ (u - m.v_gross[k])
            if config.max_theta_step is not None:
                step *= min(1.0, config.max_theta_step / np.linalg.norm(step))
            theta_star = theta[k, s] + step
            dv = m.v_final[k] - m.v_gross[k]
            A_star = A[k, s] + np.outer(A[k, s] @ (u - m.v_final[k]), M * dv) / (dv @ (M * dv))
            d2 = ((learner.coords - learner.coords[s]) ** 2).sum(-1)
            h = np.exp(-d2 / (2 * sch.sigma(t) ** 2))
            h_out = np.exp(-d2 / (2 * sch.sigma_out(t) ** 2))
            np.testing.assert_allclose(learner.w[k], w[k] + sch.eps(t) * h[:, None] * (u - w[k]), rtol=1e-12)
            np.testing.assert_allclose(learner.theta[k], theta[k] + sch.eps_out(t) * h_out[:, None]
                                       * (theta_star - theta[k]), rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(learner.A[k], A[k] + sch.eps_out(t) * h_out[:, None, None]
                                       * (A_star - A[k]), rtol=1e-10, atol=1e-9)


def test_same_seed_same_run_bit_for_bit_and_lockstep_equals_single():
    a = Learner(Config(seeds=(3,)))
    b = Learner(Config(seeds=(3,)))
    both = Learner(Config(seeds=(2, 3, 4)))
    for learner in (a, b, both):
        learner.step(400)
    for name in ("w", "theta", "A"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        np.testing.assert_array_equal(getattr(a, name)[0], getattr(both, name)[1])
    np.testing.assert_array_equal(positioning_error(a, 200), positioning_error(b, 200))
    c = Learner(Config(seeds=(4,)))
    c.step(400)
    assert not np.array_equal(a.w, c.w)


def test_short_training_lowers_the_error_substantially():
    learner = Learner(Config(seeds=(0, 1)))
    before = positioning_error(learner, 500)
    learner.step(2000)
    after = positioning_error(learner, 500)
    assert np.all(before[:, 1] > 0.1)
    assert np.all(after[:, 1] < 0.03)
    assert np.all(after[:, 1] < before[:, 1] / 10)
    assert np.all(after[:, 2] <= after[:, 1]) and np.all(after[:, 1] <= after[:, 0])


def test_guard_skips_the_A_update_and_is_counted():
    learner = Learner(Config(min_delta_v=10.0, lattice_shape=(3, 3, 3)))
    A = learner.A.copy()
    learner.step(20)
    assert learner.guard_count.tolist() == [20]
    np.testing.assert_array_equal(learner.A, A)
    assert learner.t == 20


def test_unseen_end_effector_teaches_nothing():
    class BlindArm(World):
        def move(self, theta, network=None, measure=False):
            return np.full(np.shape(theta)[:-1] + (4,), np.nan)

    config = Config(lattice_shape=(3, 3, 3), init=InitConfig(kind="book"))
    base = World.from_config(config)
    learner = Learner(config.replace(init=InitConfig()), None)
    learner.world = BlindArm(base.arm, base.cameras, base.workspace)
    theta, A, w = learner.theta.copy(), learner.A.copy(), learner.w.copy()
    learner.step(5)
    assert learner.unseen_count.tolist() == [5]
    np.testing.assert_array_equal(learner.theta, theta)
    np.testing.assert_array_equal(learner.A, A)
    assert not np.array_equal(learner.w, w)  # the target was seen, so the input map learns


def test_divergence_stops_that_network_and_changes_nothing():
    learner = Learner(Config(seeds=(0, 1)))
    learner.step(10)
    learner.A[1] *= 1e12
    before = {n: getattr(learner, n).copy() for n in ("w", "theta", "A")}
    learner.step(3)
    assert learner.diverged.tolist() == [False, True]
    assert learner.diverged_at.tolist() == [-1, 10]
    for name, value in before.items():
        np.testing.assert_array_equal(getattr(learner, name)[1], value[1])
        assert not np.array_equal(getattr(learner, name)[0], value[0])  # network 0 goes on
    with pytest.raises(DivergenceError, match="seed 1 at step 10"):
        learner.check()


def test_extension_and_restore_change_the_arm_the_world_uses():
    learner = Learner(Config())
    arm = learner.world.arm
    theta = np.array([0.2, 0.7, 1.4])
    learner.extend_last_segment()
    assert learner.extended and learner.world.arm.extension == pytest.approx(0.05)
    assert not np.allclose(learner.world.move(theta), arm.forward(theta) @ np.zeros((3, 4)) + learner.world.look(arm.forward(theta)))
    learner.extend_last_segment()  # idempotent: relative to the original arm
    assert learner.world.arm.extension == pytest.approx(0.05)
    learner.restore_segment()
    assert not learner.extended and learner.world.arm is arm


def test_positioning_with_k_corrections_and_reach():
    learner = Learner(Config())
    learner.step(1500)
    target = np.array([0.3, 0.1, 0.1])
    out = learner.reach(target, corrections=2)
    s = out["winner"]
    u = learner.world.look(target)
    th = learner.theta[0, s] + learner.A[0, s] @ (u - learner.w[0, s])
    np.testing.assert_allclose(out["thetas"][0], th)
    th1 = th + learner.A[0, s] @ (u - learner.world.move(th))
    np.testing.assert_allclose(out["thetas"][1], th1)
    assert out["thetas"].shape == (3, 3) and out["errors"].shape == (3,)
    assert out["inside_workspace"]
    p = learner.position(np.stack([u, u]), corrections=0)
    assert p.thetas.shape == (1, 1, 2, 3)
    with pytest.raises(ValueError, match="corrections must be >= 0"):
        learner.position(u[None], corrections=-1)


def test_learn_at_a_placed_target():
    learner = Learner(Config(seeds=(0, 1)))
    state = [rng.bit_generator.state for rng in learner.train_rngs]
    learner.learn_at([0.3, 0.0, 0.1])
    assert learner.t == 1
    np.testing.assert_allclose(learner.last.target, [[0.3, 0.0, 0.1]] * 2)
    assert [rng.bit_generator.state for rng in learner.train_rngs] == state
    with pytest.raises(ValueError, match="finite"):
        learner.learn_at([np.nan, 0, 0])


def test_winners_in_blocks_of_targets_are_the_winners_of_all_at_once(monkeypatch):
    """A large evaluation is scored in blocks of targets (memory); the winners must not change."""
    import vmc.model.learner as learner_module

    rng = np.random.default_rng(0)
    w, u, metric = rng.normal(size=(3, 50, 4)), rng.normal(size=(3, 1001, 4)), rng.uniform(0.5, 2.0, (3, 4))
    at_once = learner_module.winners(w, u, metric)
    brute = (((u[:, :, None, :] - w[:, None, :, :]) ** 2) * metric[:, None, None, :]).sum(-1).argmin(-1)
    assert np.array_equal(at_once, brute)
    monkeypatch.setattr(learner_module, "_SCORE_BLOCK", 3 * 50 * 7)  # blocks of 7 targets, the last one short
    assert np.array_equal(learner_module.winners(w, u, metric), at_once)


@pytest.mark.parametrize("arm, kind", [("arm3", "workspace"), ("arm5", "workspace"), ("arm3", "book")])
def test_initial_poses_tested_in_blocks_are_those_tested_all_at_once(monkeypatch, arm, kind):
    """The initial poses are drawn a batch at a time and tested against the target images a block
    at a time (cheaper), the networks in threads; the learner that comes out is the one a whole
    batch at once in one thread gives."""
    import dataclasses

    import vmc.model.initial as initial_module

    config = Config(arm=arm, seeds=(0, 1, 2))
    config = dataclasses.replace(config, init=dataclasses.replace(config.init, kind=kind))
    monkeypatch.setenv("VMC_THREADS", "3")
    blocks = Learner(config)
    monkeypatch.setattr(initial_module, "_POSE_BLOCK", 1 << 20)  # one block: the whole batch, all targets
    monkeypatch.setenv("VMC_THREADS", "1")
    whole = Learner(config)
    for name in ("w", "theta", "A", "metric"):
        np.testing.assert_array_equal(getattr(blocks, name), getattr(whole, name), err_msg=name)
    # The generators go on alike: the next targets are the same.
    assert all(np.array_equal(a.random(5), b.random(5)) for a, b in zip(blocks.train_rngs, whole.train_rngs))
