"""Change detection from the cameras alone, and the fast re-learning response."""

import dataclasses

import numpy as np
import pytest

from vmc import Config, ConfigError, Learner, positioning_error
from vmc.io.maps import load_learner, map_bytes
from vmc.beyond.relearn import ReLearner, RelearnConfig, fit_fundamental, node_spacing, sampson_distance
from vmc.world.sensors import parse_sensor
from vmc.world.world import World


EVAL_TARGETS = 10_000  # for the recovery ratios of the slow tests


def _feed(detector, misses, start=0):
    """Present gross misses of the given sizes (K networks, one value per step)."""
    fired = []
    for i, e in enumerate(misses):
        u = np.zeros((detector.K, 4))
        v = np.zeros((detector.K, 4))
        v[:, 0] = e
        if detector.observe(start + i, u, v, np.ones((detector.K, 4))).any():
            fired.append(start + i)
    return fired


def test_detector_fires_soon_after_a_jump_and_not_on_falling_noisy_errors():
    rng = np.random.default_rng(0)
    c = RelearnConfig(window=25, reference=300, factor=3.0, warmup=0)
    falling = 0.01 * np.exp(-np.arange(3000) / 1500) * rng.lognormal(0, 0.8, 3000)  # heavy-tailed, falling
    d = ReLearner(c, K=1)
    assert _feed(d, falling) == []
    jump = 10 * falling[-1] * rng.lognormal(0, 0.8, 100)
    fired = _feed(d, jump, start=3000)
    assert len(fired) == 1 and 3000 < fired[0] <= 3000 + c.window  # once, within a window
    assert d.alarms == [(0, fired[0])] and d.responding(fired[0] + 10).all()


def test_detector_waits_for_the_warmup():
    d = ReLearner(RelearnConfig(warmup=1000, reference=50, window=10), K=2)
    assert _feed(d, [0.001] * 100 + [1.0] * 100) == []
    assert _feed(d, [0.001] * 100 + [1.0] * 50, start=1000) != []


def test_relearn_options_are_checked():
    for kwargs in ({"factor": 1.0}, {"window": 0}, {"strength": 1.5}, {"radius": -1}, {"warmup": 1.5},
                   {"a_strength": 2}, {"w_strength": -0.1}, {"follow": 1.5}, {"follow": -1}, {"follow_radius": 0},
                   {"epipolar": "yes"}, {"epipolar_arm": 0.5}, {"epipolar_camera": 1.5}, {"catch_up": 1},
                   {"respond": "no"}, {"a_transfer": "jacobian"}):
        with pytest.raises(ConfigError) as err:
            RelearnConfig(**kwargs)
        assert "\n" not in str(err.value)
    with pytest.raises(ConfigError):
        Config(relearn={"factor": 3})
    assert Config().relearn is None and Learner(Config(lattice_shape=(3, 4, 2))).relearn is None


def test_detection_alone_leaves_learning_bit_identical():
    plain = Learner(Config(lattice_shape=(3, 4, 2), seeds=(0, 1)))
    watched = Learner(Config(lattice_shape=(3, 4, 2), seeds=(0, 1), relearn=RelearnConfig(respond=False)))
    plain.step(400, kernel=False)  # the NumPy rule, as the watched learner's (vmc.model.kernel does not cover relearn)
    watched.step(400)
    for name in ("w", "theta", "A"):
        assert np.array_equal(getattr(plain, name), getattr(watched, name))


def test_the_catch_up_ring_keeps_the_last_steps_increments_in_order():
    learner = Learner(Config(lattice_shape=(3, 4, 2), seeds=(0, 1), relearn=RelearnConfig(window=10)))
    r = learner.relearn
    seen = []
    for _ in range(8):
        learner.step(1)
        seen.append((learner.last.winner.copy(), learner.last.u.copy(), learner.last.theta_gross.copy()))
    n = r.past_winner.shape[1]
    assert n == 5 and r.past_count == 8  # window // 2 steps
    for j, (winner, u, theta) in enumerate(seen[-n:]):
        i = (r.past_count - n + j) % n
        assert np.array_equal(r.past_winner[:, i], winner)
        assert np.array_equal(r.past_u[:, i], u) and np.array_equal(r.past_theta[:, i], theta)


def test_catch_up_passes_on_the_steps_before_the_alarm_and_nothing_else():
    """Two copies of one trained learner, with and without catch-up: alike until the alarm; at the
    alarm the catch-up copy has also passed on the increments of the window // 2 steps before."""
    trained = Learner(Config(seeds=(0, 1), relearn=RelearnConfig()))
    trained.step(5000)
    with_catch_up = load_learner("copy", map_bytes(trained))
    without = load_learner("copy", map_bytes(trained))
    without.relearn.config = dataclasses.replace(without.relearn.config, catch_up=False)
    for learner in (with_catch_up, without):
        learner.extend_last_segment()
    for _ in range(40):  # the alarm comes within ~15 steps of the change
        assert np.array_equal(with_catch_up.theta, without.theta)
        with_catch_up.step(1)
        without.step(1)
        if with_catch_up.relearn.alarms:
            break
    assert with_catch_up.relearn.alarms and with_catch_up.relearn.alarms == without.relearn.alarms
    moved = np.abs(with_catch_up.theta - without.theta).max(axis=-1)  # (K, N)
    k, _ = with_catch_up.relearn.alarms[0]
    r = with_catch_up.relearn
    assert all(moved[j].max() == 0 for j in range(trained.K) if j != k)  # no alarm there yet
    # The extra increments spread from the earlier steps' winners, falling off with distance
    # (measured: median 0.42 rad in the nearest third of the nodes, 0.23 in the farthest).
    w, m = without.w[k], without.metric[k]
    d = np.sqrt(np.einsum("rnj,rnj,j->rn", w[:, None] - w[r.past_winner[k]][None], w[:, None] - w[r.past_winner[k]][None], m))
    near = d.min(axis=1)
    rho = r.config.radius * r.spacing[k]
    assert moved[k][near < 0.5 * rho].min() > 0
    order = np.argsort(near)
    third = len(order) // 3
    assert np.median(moved[k][order[:third]]) > 1.4 * np.median(moved[k][order[-third:]])


@pytest.mark.parametrize("a_transfer", ["relative", "increment"])
def test_the_winners_change_of_A_reaches_the_other_nodes(a_transfer):
    """relative: node r gets c_r R A_r with R = ΔA pinv(A_s), the winner's change as a map of joint
    space; increment: c_r ΔA. c_r > 0 falls with the distance from the winner; the winner gets none."""
    learner = Learner(Config(lattice_shape=(3, 4, 2), seeds=(0,),
                             relearn=RelearnConfig(w_strength=0, follow=0, a_transfer=a_transfer)))
    learner.step(50)
    r, s = learner.relearn, 5
    r.since[0], r.spacing[0] = learner.t, node_spacing(learner.w[0], learner.metric[0])
    A0 = learner.A[0].copy()
    R = 0.01 * np.random.default_rng(1).normal(size=(3, 3))
    d_A = R @ A0[s]  # within the row space of A_s
    r._transfer(learner, 0, learner.t, s, np.zeros(3), d_A, learner.w[0, s], learner.w[0, s], learner.theta[0, s])
    change = learner.A[0] - A0
    assert np.all(change[s] == 0)
    shape = np.einsum("lm,nmj->nlj", R, A0) if a_transfer == "relative" else np.broadcast_to(d_A, A0.shape)
    others = np.arange(len(A0)) != s
    c = np.einsum("nlj,nlj->n", change, shape)[others] / np.einsum("nlj,nlj->n", shape, shape)[others]
    np.testing.assert_allclose(change[others], c[:, None, None] * shape[others], atol=1e-12)
    d = np.sqrt(np.einsum("nj,nj,j->n", learner.w[0] - learner.w[0, s], learner.w[0] - learner.w[0, s], learner.metric[0]))[others]
    assert np.all(c > 0) and np.all(np.diff(c[np.argsort(d)]) <= 1e-15)


def test_the_relative_change_of_A_stays_the_size_of_the_winners_for_a_redundant_arm(monkeypatch):
    """The 5-joint arm's A_r (5 × 4) have a 4th singular value near zero (images of 3-D points span
    3 dimensions), and it differs from node to node by orders of magnitude; R = ΔA pinv(A_s)
    leaves it out, or a winner with the smallest would change the others hugely."""
    import vmc.beyond.relearn as relearn_module

    learner = Learner(Config(arm="arm5", lattice_shape=(3, 4, 2), seeds=(0,), relearn=RelearnConfig(w_strength=0, follow=0)))
    learner.step(300)
    sv = np.linalg.svd(learner.A[0], compute_uv=False)
    assert np.median(sv[:, -1] / sv[:, 0]) < 1e-2  # the premise (measured 8e-4 and less)
    r = learner.relearn
    s = int(np.argmin(sv[:, -1]))  # the winner whose 4th singular value is the smallest
    # How small it gets depends on the last bits of the arithmetic (BLAS's kernels differ from
    # one processor to another): from 2e-4 of the largest to 1e-6 and less. The winner's is set
    # to 1e-6 here, so that the test does not depend on the processor.
    U, S, Vt = np.linalg.svd(learner.A[0, s], full_matrices=False)
    S[-1] = 1e-6 * S[0]
    learner.A[0, s] = (U * S) @ Vt
    r.spacing[0] = node_spacing(learner.w[0], learner.metric[0])
    # A rank-one change as step 7 makes it, from an image move Δv mostly along the images' own
    # directions, 5 % off them (a real move's curvature): along the image direction A_s nearly ignores.
    dv = 0.01 * (Vt[0] + 0.05 * Vt[-1])
    d_A = np.outer(np.full(5, 0.01), dv) / (dv @ dv)

    def largest_change(rcond):
        monkeypatch.setattr(relearn_module, "_RCOND", rcond)
        probe = load_learner("copy", map_bytes(learner))
        probe.relearn.since[0] = probe.t
        before = probe.A[0].copy()
        probe.relearn._transfer(probe, 0, probe.t, s, np.zeros(5), d_A, probe.w[0, s], probe.w[0, s], probe.theta[0, s])
        return np.abs(probe.A[0] - before).max()

    # Measured over seeds 0-5: 0.16-0.24 times with the cut, 35-290 times without.
    assert largest_change(relearn_module._RCOND) < 5 * np.abs(d_A).max()
    assert largest_change(1e-15) > 20 * np.abs(d_A).max()  # the plain pseudo-inverse


def test_node_spacing_of_a_regular_grid():
    g = np.stack(np.meshgrid(np.arange(4), np.arange(3), np.arange(2), [0.0], indexing="ij"), -1).reshape(-1, 4)
    assert node_spacing(0.01 * g, np.ones(4)) == pytest.approx(0.01)


@pytest.mark.parametrize("sensor", [None, "512:centroid:0.3"])
def test_the_fitted_epipolar_geometry_holds_for_a_fixed_camera_pair_and_breaks_after_a_shift(sensor):
    config = Config()
    if sensor is not None:
        config = config.replace(sensors=(parse_sensor(sensor),) * 2)
    world = World.from_config(config)
    rng = np.random.default_rng(0)

    def pairs(n):
        u = world.look(config.workspace.sample(rng, n))
        return u[np.isfinite(u).all(-1)]

    ref = pairs(900)
    F = fit_fundamental(ref[:, :2], ref[:, 2:])
    scale = np.median(sampson_distance(F, ref[:, :2], ref[:, 2:]))
    fresh, size = pairs(36), ref.std()
    fresh_r = np.median(sampson_distance(F, fresh[:, :2], fresh[:, 2:]))
    world.shift_camera(1, 0.02, 0.0, 0.01, 1.0, 0.5)
    moved = pairs(36)
    moved_r = np.median(sampson_distance(F, moved[:, :2], moved[:, 2:]))
    if sensor is None:
        assert scale < 1e-12 * size and fresh_r < 1e-12 * size  # exact up to rounding
    else:
        assert fresh_r < 1.5 * scale  # the noise alone (0.3 px)
    assert moved_r > 0.02 * size and moved_r > 10 * scale  # measured ~7e-4 = 0.05 of the image's spread


def test_too_few_image_pairs_leave_the_decision_to_the_regression():
    assert fit_fundamental(np.zeros((5, 2)), np.zeros((5, 2))) is None
    assert fit_fundamental(np.zeros((20, 2)), np.ones((20, 2))) is None  # all in one point
    d = ReLearner(RelearnConfig(), K=2)
    d._fit_epipolar(0)  # nothing recorded yet
    d._decide(0)
    assert np.isnan(d.epi_scale[0]) and d.verdict[0] == 0


@pytest.fixture(scope="module")
def trained_pair():
    """Two learners trained identically for 5000 steps, one with fast re-learning switched on."""
    out = []
    for relearn in (None, RelearnConfig()):
        learner = Learner(Config(seeds=(0, 1), relearn=relearn))
        learner.step(5000, kernel=False)  # both the NumPy rule (vmc.model.kernel does not cover relearn)
        out.append(learner)
    return out


def test_a_real_change_fires_the_alarm_and_the_response_recovers_faster(trained_pair):
    book, fast = trained_pair
    assert fast.relearn.alarms == []  # no false alarm in 5000 steps of normal learning
    assert np.array_equal(book.theta, fast.theta)  # without an alarm, the same learning
    for learner in (book, fast):
        learner.extend_last_segment()
    fast.step(30)
    assert sorted(k for k, _ in fast.relearn.alarms) == [0, 1]
    assert all(5000 < t <= 5030 for _, t in fast.relearn.alarms)  # noticed within 30 steps
    assert np.all(fast.relearn.verdict == -1) and np.all(fast.relearn.kappa == 0)  # the arm changed
    book.step(300, kernel=False)
    fast.step(270)
    e_book, e_fast = positioning_error(book, 500)[:, 1], positioning_error(fast, 500)[:, 1]
    assert np.all(e_fast < 0.6 * e_book)


def _copy(learner):
    """A learner that goes on bit for bit as `learner` would (through its map bytes)."""
    return load_learner("copy", map_bytes(learner))


def _watch(learner, until: int, worst: float = 0.0) -> float:
    """Step to `until`; the largest ratio the detector saw after its warm-up, looked at every 5th
    step (an alarm at any step is in `alarms`; the ratio is a median over the last 25 steps)."""
    while learner.t < until:
        learner.step(5)
        if learner.t >= learner.config.relearn.warmup:
            worst = max(worst, float(np.nanmax(learner.relearn.ratio())))
    return worst


@pytest.fixture(scope="module")
def relearn_at_7000():
    """8 seeds of normal learning with fast re-learning on, to step 7000, where the slow tests make
    their change (one run shared: each test goes on from a copy), and the largest detector ratio."""
    learner = Learner(Config(seeds=tuple(range(8)), relearn=RelearnConfig()))
    return learner, _watch(learner, 7000)


@pytest.mark.slow
def test_no_false_alarms_in_a_full_run_of_8_seeds(relearn_at_7000):
    """10 000 steps of normal learning in 8 seeds: the detector never fires; largest ratio well below."""
    learner, worst = _copy(relearn_at_7000[0]), relearn_at_7000[1]
    worst = _watch(learner, 10_000, worst)
    assert learner.relearn.alarms == []
    assert worst < 0.6 * learner.config.relearn.factor  # measured 2.7 (t ≈ 7000-9000) against 5


@pytest.mark.slow
def test_fast_relearning_after_the_extension_8_seeds(relearn_at_7000):
    """The issue's protocol: extension at 7000; 300 steps later, and at 10 000. Evaluated on 10 000
    targets: the error is heavy-tailed, and a mean over 1000 varies by ~5 % per seed."""
    result = {}
    for name, relearn in (("book", None), ("relearn", RelearnConfig())):
        if relearn is None:  # the book's rule (compiled: its whole runs converge as NumPy's do)
            learner = Learner(Config(seeds=tuple(range(8)), relearn=relearn))
            learner.step(7000)
        else:
            learner = _copy(relearn_at_7000[0])
        pre = np.median(positioning_error(learner, EVAL_TARGETS)[:, 1])
        learner.extend_last_segment()
        learner.step(300)
        at300 = np.median(positioning_error(learner, EVAL_TARGETS)[:, 1])
        learner.step(2700)
        result[name] = (pre, at300, np.median(positioning_error(learner, EVAL_TARGETS)[:, 1]))
    pre, at300, final = result["relearn"]
    assert at300 < 1.45 * pre  # measured 1.31x (1.32x in expectation; 1.58x before catch-up and the relative ΔA)
    assert at300 < 0.3 * result["book"][1]  # measured 0.22
    assert final < 0.95 * result["book"][2]  # no loss of final accuracy: lower (measured 0.82)


@pytest.mark.slow
def test_fast_relearning_after_a_camera_shift_8_seeds(relearn_at_7000):
    """Camera 2 moved and turned at 7000: the input map follows the image (κ = 1 by the epipolar test)."""
    learner = _copy(relearn_at_7000[0])
    pre = np.median(positioning_error(learner, EVAL_TARGETS)[:, 1])
    learner.world.shift_camera(1, 0.02, 0.0, 0.01, 1.0, 0.5)
    learner.step(300)
    at300 = np.median(positioning_error(learner, EVAL_TARGETS)[:, 1])
    assert sorted(k for k, _ in learner.relearn.alarms) == list(range(8))
    assert np.all(learner.relearn.kappa == 1)
    assert at300 < 1.45 * pre  # measured 1.34x with these seeds and targets (1.33x in docs/beyond-the-book.md)


@pytest.mark.slow
@pytest.mark.parametrize("sensor", [None, "512:centroid:0.3"])
def test_the_epipolar_test_tells_a_camera_shift_from_an_arm_change_8_seeds(sensor, relearn_at_7000):
    """Real runs: 30 steps after the change, every seed has its alarm and the right verdict."""
    c = RelearnConfig()
    if sensor is None:
        trained = relearn_at_7000[0]
    else:
        trained = Learner(Config(seeds=tuple(range(8)), relearn=c, sensors=(parse_sensor(sensor),) * 2))
        trained.step(7000)
    for change in ("extend", "shift"):
        learner = _copy(trained)
        if change == "extend":
            learner.extend_last_segment()
        else:
            learner.world.shift_camera(1, 0.02, 0.0, 0.01, 1.0, 0.5)
        learner.step(30)
        r = learner.relearn
        assert sorted(k for k, _ in r.alarms) == list(range(8))
        if change == "extend":  # measured q <= 1.3 with image noise, ~0 without
            assert np.all(r.verdict == -1) and np.all(r.kappa == 0)
            assert np.all(r.epi_ratio < 0.8 * c.epipolar_arm)
        else:  # measured q 16-24 with image noise, ~5e7 without
            assert np.all(r.verdict == 1) and np.all(r.kappa == 1)
            assert np.all(r.epi_ratio > 2.5 * c.epipolar_camera)
