"""The redundant 5-joint arm: null-space machinery (vmc.model.redundant) and the diagonal-path test (vmc.experiments.paths)."""

import numpy as np
import pytest

from vmc import Config, ConfigError, Learner, positioning_error
from vmc.experiments.paths import diagonal, path_test, smoothness, trace_diagonal
from vmc.model.redundant import midrange, null_space_projector, secant_update


def _true_projector(learner, theta, k):
    """The true null-space projector at joint angles theta (M, L), from the cameras' Jacobian (tests only)."""
    eps = 1e-6
    I = np.eye(learner.L) * eps
    B = np.swapaxes((learner.world.move(theta[:, None] + I) - learner.world.move(theta[:, None] - I)) / (2 * eps), -1, -2)
    return null_space_projector(B, 3, np.sqrt(learner.metric[k])[None])


# --- the projector and the secant update ------------------------------------------------------


def test_projector_is_orthogonal_to_the_jacobian():
    rng = np.random.default_rng(0)
    B = rng.normal(size=(6, 4, 3)) @ rng.normal(size=(6, 3, 5))  # rank 3, like the image Jacobian
    P = null_space_projector(B, 3)
    assert P.shape == (6, 5, 5)
    np.testing.assert_allclose(B @ P, 0.0, atol=1e-10)  # moves in the null space are not seen
    np.testing.assert_allclose(P @ P, P, atol=1e-12)
    np.testing.assert_allclose(P, np.swapaxes(P, -1, -2), atol=1e-12)
    np.testing.assert_allclose(np.trace(P, axis1=-2, axis2=-1), 2.0)
    # Row weights (the camera metric) do not change an exact null space.
    np.testing.assert_allclose(null_space_projector(B, 3, np.array([1.0, 1.0, 40.0, 40.0])), P, atol=1e-9)


def test_projector_picks_the_least_moved_directions_of_a_noisy_jacobian():
    rng = np.random.default_rng(1)
    B = rng.normal(size=(4, 3)) @ rng.normal(size=(3, 5))
    P = null_space_projector(B + 1e-4 * rng.normal(size=B.shape), 3)
    np.testing.assert_allclose(B @ P, 0.0, atol=1e-3)


def test_projector_edge_cases():
    assert not null_space_projector(np.ones((4, 3)), 3).any()  # no redundancy: nothing to remove
    with pytest.raises(ValueError):
        null_space_projector(np.ones((4, 5)), 6)


def test_secant_update_fits_the_pair_and_keeps_other_directions():
    rng = np.random.default_rng(2)
    B = rng.normal(size=(3, 4, 5))
    d_theta, dv = rng.normal(size=(3, 5)), rng.normal(size=(3, 4))
    B_star = secant_update(B, d_theta, dv)
    np.testing.assert_allclose(np.einsum("kml,kl->km", B_star, d_theta), dv, atol=1e-12)
    other = rng.normal(size=(3, 5))
    other -= (np.einsum("kl,kl->k", other, d_theta) / np.einsum("kl,kl->k", d_theta, d_theta))[:, None] * d_theta
    np.testing.assert_allclose(np.einsum("kml,kl->km", B_star, other), np.einsum("kml,kl->km", B, other), atol=1e-12)
    # A pair the cameras did not see, or no movement at all, teaches nothing.
    dv[0] = np.nan
    d_theta[1] = 0.0
    B_star = secant_update(B, d_theta, dv)
    np.testing.assert_array_equal(B_star[:2], B[:2])


def test_midrange():
    np.testing.assert_allclose(midrange([-1.0, 0.0, -np.inf], [1.0, 2.0, np.inf]), [0.0, 1.0, 0.0])


# --- configuration ------------------------------------------------------------------------------


def test_config_options_are_validated():
    for bad in ({"null_space": "true"}, {"null_space_gain": 1.5}, {"midrange_gain": -0.1},
                {"null_space_explore": -0.01}, {"null_space_explore": float("nan")}):
        with pytest.raises(ConfigError):
            Config(**bad)
    assert Config.book().null_space == "none"
    assert Config().null_space == "learned"


def test_three_joint_arm_is_untouched_by_the_option():
    """No null space: the option builds nothing and the run is bit-identical to null_space='none'."""
    on = Learner(Config(arm="arm3", seeds=(0, 1)))
    off = Learner(Config(arm="arm3", seeds=(0, 1), null_space="none"))
    assert on.redundancy is None
    on.step(150)
    off.step(150)
    for a, b in ((on.w, off.w), (on.theta, off.theta), (on.A, off.A)):
        np.testing.assert_array_equal(a, b)


def test_book_rule_builds_no_resolver_on_arm5():
    assert Learner(Config.book(arm="arm5", seeds=(0,))).redundancy is None


# --- learning on the 5-joint arm -----------------------------------------------------------------


@pytest.fixture(scope="module")
def arm5_short():
    """Two arm5 networks after 800 steps, and their error before learning."""
    learner = Learner(Config(arm="arm5", seeds=(0, 1)))
    before = positioning_error(learner, 300)
    learner.step(800)
    return learner, before


def test_short_arm5_run_lowers_the_error(arm5_short):
    learner, before = arm5_short
    after = positioning_error(learner, 300)
    assert np.all(after[:, 1] < 0.5 * before[:, 1])
    assert np.all(after[:, 1] < 0.06)
    assert not learner.diverged.any()


def test_learned_null_space_matches_the_true_one(arm5_short):
    """With the exploratory moves the learned N_r is close to the true null space at θ_r."""
    learner, _ = arm5_short
    for k in range(learner.K):
        learned = null_space_projector(learner.redundancy.B[k], 3, np.sqrt(learner.metric[k])[None])
        true = _true_projector(learner, learner.theta[k], k)
        assert np.median(np.linalg.norm(learned - true, axis=(1, 2))) < 0.2  # 2 would be unrelated


def test_learned_a_has_almost_no_null_space_part(arm5_short):
    """A_r ≈ minimum-norm inverse: its part in the true null space is small against A_r itself."""
    learner, _ = arm5_short
    true = _true_projector(learner, learner.theta[0], 0)
    null_part = np.linalg.norm(true @ learner.A[0], axis=(1, 2))
    assert np.median(null_part) < 0.1 * np.median(np.linalg.norm(learner.A[0], axis=(1, 2)))


def test_resolver_removes_the_null_space_part_of_a_and_pulls_only_within_it():
    learner = Learner(Config(arm="arm5", seeds=(0, 1), midrange_gain=0.5))
    learner.step(100)
    res, last = learner.redundancy, learner.last
    rng = np.random.default_rng(3)
    A_star, theta_star = rng.normal(size=(2, 5, 4)), rng.normal(size=(2, 5))
    theta_new, A_new = res.adjust(last.winner, theta_star, A_star, last.theta_gross, last.v_gross,
                                  last.theta_final, last.v_final)
    P = res.last_projector
    np.testing.assert_allclose(P @ A_new, 0.0, atol=1e-10)  # A* keeps no null-space part
    np.testing.assert_allclose(A_new, A_star - P @ A_star)
    pull = theta_new - theta_star  # the mid-range pull moves θ* only within the null space
    np.testing.assert_allclose(np.einsum("kij,kj->ki", P, pull), pull, atol=1e-12)
    np.testing.assert_allclose(pull, -0.5 * np.einsum("kij,kj->ki", P, theta_star - res.theta0))


# --- the path test ------------------------------------------------------------------------------


def test_smoothness_of_known_sequences():
    t = np.linspace(0, 1, 11)[:, None] * np.array([1.0, -2.0, 0.5])  # equal steps: max jump 0.2 (joint 2)
    targets = np.linspace(0, 1, 11)[:, None] * np.array([0.3, 0.4, 0.0])
    s = smoothness(t, targets)
    assert s.max_jump == pytest.approx(0.2) and s.median_jump == pytest.approx(0.2)
    assert s.ratio == pytest.approx(1.0)
    assert s.path_step == pytest.approx(0.05)
    jumped = t.copy()
    jumped[6:, 0] += 1.0  # a jump of 1 rad in joint 1 between points 5 and 6
    s = smoothness(jumped, targets)
    assert s.worst == 5 and s.max_jump == pytest.approx(1.1) and s.ratio == pytest.approx(5.5)


def test_diagonal_runs_corner_to_corner():
    config = Config()
    d = diagonal(config.workspace, 5)
    np.testing.assert_allclose(d[0], config.workspace.low)
    np.testing.assert_allclose(d[-1], config.workspace.high)
    with pytest.raises(ValueError):
        diagonal(config.workspace, 1)


def test_trace_diagonal_is_smooth_after_short_learning(arm5_short):
    learner, _ = arm5_short
    trace = trace_diagonal(learner, 30, network=0)
    assert trace.thetas.shape == (30, 5) and trace.winners.shape == (30,)
    assert smoothness(trace.thetas, trace.targets).ratio < 6


def test_path_test_writes_the_stroboscope(tmp_path):
    pytest.importorskip("matplotlib")
    report = path_test(Config(arm="arm3", seeds=(0,)), steps=200, n_points=12, out=tmp_path)
    assert report.picture is not None and (tmp_path / "path_arm3.png").stat().st_size > 10_000
    assert "ratio" in report.summary()


# --- the numbers (8 seeds, as quoted in docs/redundant.md) ------------------------------


@pytest.mark.slow
def test_arm5_converges_in_at_least_7_of_8_seeds():
    learner = Learner(Config(arm="arm5", seeds=tuple(range(8))))
    learner.step(6000)
    e = positioning_error(learner)
    assert np.sum(e[:, 1] < 0.003) >= 7
    assert np.median(e[:, 1]) <= 0.003 and np.median(e[:, 2]) <= 0.001
    ratios = [smoothness(trace_diagonal(learner, 50, k).thetas).ratio for k in range(8)]
    assert max(ratios) < 4


def test_vmc_path_command_and_flags(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    from vmc.cli import build_parser, config_from_args, main

    assert main(["path", "--arm", "arm3", "--seeds", "1", "--steps", "50", "--points", "6",
                 "--out", str(tmp_path)]) == 0
    assert (tmp_path / "path_arm3.png").exists() and "ratio" in capsys.readouterr().out
    parse = build_parser().parse_args
    book = config_from_args(parse(["curve", "--out", "x", "--arm", "arm5", "--book"]), (0,))
    assert book.null_space == "none"
    custom = config_from_args(parse(["curve", "--out", "x", "--null-space-explore", "0.02", "--midrange-gain", "0.1"]), (0,))
    assert (custom.null_space, custom.null_space_explore, custom.midrange_gain) == ("learned", 0.02, 0.1)
