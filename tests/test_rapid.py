"""Rapid learning (vmc.beyond.rapid, vmc.beyond.self_model): knee schedules, pose memory, self-model, real runs."""

import numpy as np
import pytest

from vmc import Config, ConfigError, Learner, positioning_error
from vmc.model.config import Schedules
from vmc.io.config_file import config_from_dict, config_to_dict, gallery_config
from vmc.io.maps import load_learner, map_bytes
from vmc.beyond.rapid import KneeSchedule, RapidConfig
from vmc.beyond.relearn import RelearnConfig
from vmc.experiments.variants import movements_to, parse_variant, run_variant, Change, table


def test_knee_schedule_reaches_its_knee_then_the_book_final_at_t_max():
    book = Schedules().sigma  # σ: 3 -> 0.1 over t_max 10 000
    s = KneeSchedule.of(book, 700, 0.6)
    assert s(0) == pytest.approx(3.0)
    assert s(350) == pytest.approx(3.0 * (0.1 / 3.0) ** 0.3)
    assert s(700) == pytest.approx(3.0 * (0.1 / 3.0) ** 0.6) == s(5000)  # held until the book catches up
    assert s(6000) == pytest.approx(book(6000)) and s(8000) == pytest.approx(book(8000))
    assert s(10_000) == pytest.approx(0.1) and s(50_000) == pytest.approx(0.1)
    t = np.array([0.0, 350.0, 700.0, 20_000.0])
    assert np.allclose(s(t), [s(float(x)) for x in t])
    # knee_progress 1: the book's form with t_max = knee_t
    book700 = KneeSchedule.of(Schedules().eps, 700, 1.0)
    assert book700(350) == pytest.approx(Schedules().with_t_max(700).eps(350))


def test_rapid_schedules_are_idempotent_and_the_default_stays_the_book():
    r = RapidConfig()
    once = r.schedules(Schedules())
    assert r.schedules(once) == once  # a saved learner's (already knee) schedules come back the same
    learner = Learner(Config(rapid=r))
    assert learner.config.schedules == once and learner.config.schedules.sigma_out(0) == 2.0
    assert Config().rapid is None  # the book's rule stays the default


@pytest.mark.parametrize("changes, message", [
    ({"decay": 0}, "rapid decay must be > 0"),
    ({"decay": 1.5}, "rapid decay must be <= 1"),
    ({"radius": -1}, "rapid radius must be > 0"),
    ({"prior": float("nan")}, "rapid prior must be finite"),
    ({"spacing_every": 2.5}, "rapid spacing_every must be a whole number"),
    ({"input_knee": 0}, "rapid input_knee must be > 0"),
    ({"output_progress": 0}, "rapid output_progress must be > 0"),
    ({"memory": "yes"}, "rapid memory must be True, False or None"),
    ({"self_model": 1}, "rapid self_model must be True or False"),
    ({"replay": -1}, "rapid replay must be >= 0"),
    ({"replay": 2.5}, "rapid replay must be a whole number"),
    ({"replay_buffer": 0}, "rapid replay_buffer must be >= 1"),
    ({"model_trust": 0}, "rapid model_trust must be > 0"),
    ({"model_noise_trust": -1}, "rapid model_noise_trust must be > 0"),
    ({"model_noise_fail": float("inf")}, "rapid model_noise_fail must be finite"),
    ({"model_moves": 8}, "rapid model_moves must be >= 16"),
    ({"model_growth": 0}, "rapid model_growth must be > 0"),
    ({"model_drift": -0.1}, "rapid model_drift must be > 0"),
    ({"model_dirty": 0}, "rapid model_dirty must be > 0"),
    ({"model_sweep": 1.5}, "rapid model_sweep must be a whole number"),
])
def test_bad_rapid_values_are_refused_in_one_line(changes, message):
    with pytest.raises(ConfigError, match=message) as e:
        RapidConfig(**changes)
    assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match="rapid must be a RapidConfig"):
        Config(rapid=True)


def test_memory_pulls_poses_from_the_moves_only_and_skips_unseen_ones():
    learner = Learner(Config(rapid=RapidConfig(memory=True, replay=0), seeds=(0, 1)))
    learner.step(5)
    assert (learner.rapid.weight > 0).any() and np.isfinite(learner.rapid.poses).all()
    weight = learner.rapid.weight.copy()
    # A move the cameras did not see teaches nothing: feed a step whose moves are unseen.
    move = learner.last
    move.v_gross[:] = np.nan
    move.v_final[:] = np.nan
    learner.rapid.after_step(learner, move)
    assert np.allclose(learner.rapid.weight, weight * learner.rapid.config.decay)
    assert np.isfinite(learner.theta).all()


def test_memory_is_emptied_at_an_alarm_of_fast_relearning():
    learner = Learner(Config(rapid=RapidConfig(memory=True),
                             relearn=RelearnConfig(warmup=0, window=5, reference=20, factor=1.5), seeds=(0,)))
    learner.step(60)
    learner.extend_last_segment(0.15)
    learner.step(15)
    assert learner.relearn.alarms, "the large extension should raise an alarm"
    assert learner.rapid.cleared and learner.rapid.cleared[0][1] == learner.relearn.alarms[0][1]
    # The self-model and the replayed targets were emptied too: they showed the old arm.
    at = learner.relearn.alarms[0][1]
    assert np.isfinite(learner.rapid.targets[0]).all(-1).sum() == learner.t - at


def test_a_trusted_self_model_starts_afresh_at_the_first_move_after_a_change():
    learner = Learner(Config(rapid=RapidConfig(), seeds=(0,)))
    learner.step(80)
    assert learner.rapid.trusted[0] and not learner.rapid.restarts  # no false restart while learning
    learner.extend_last_segment(0.05)
    learner.step(1)
    assert learner.rapid.restarts == [(0, 80)] and not learner.rapid.trusted[0]
    assert np.isfinite(learner.theta).all() and np.isfinite(learner.A).all()


def test_rapid_learner_saves_and_loads_bit_for_bit():
    learner = Learner(Config(rapid=RapidConfig(), seeds=(0, 1)))
    learner.step(30)
    data = map_bytes(learner)
    copy, one = load_learner("copy", data), load_learner("one", data, network=1)
    assert copy.rapid is not None and copy.config.schedules == learner.config.schedules
    assert np.array_equal(copy.rapid.poses, learner.rapid.poses)
    assert copy.rapid.has_model.all() and np.array_equal(copy.rapid.cams, learner.rapid.cams)
    learner.step(20)
    copy.step(20)
    one.step(20)
    assert np.array_equal(copy.theta, learner.theta) and np.array_equal(copy.A, learner.A)
    # Network 1 alone goes on as it did beside network 0 (its self-model and replays are its own).
    assert np.array_equal(one.theta[0], learner.theta[1]) and np.array_equal(one.rapid.cams[0], learner.rapid.cams[1])


def test_a_map_of_the_earlier_self_model_loads_with_its_rapid_state_afresh():
    """A map saved with the tensor-form self-model of issue 15 (a Gram matrix, one replay generator,
    four configuration fields this version has not): its maps load as they were, its rapid state
    starts afresh (the moves re-teach it within a few dozen steps)."""
    import io
    import json

    learner = Learner(Config(rapid=RapidConfig(), seeds=(0,)))
    learner.step(30)
    members = dict(np.load(io.BytesIO(map_bytes(learner))))
    header = json.loads(members["header"].item())
    fields = header["config"]["fields"]["rapid"]["fields"]
    for name in ("model_noise_trust", "model_noise_fail", "model_moves", "model_growth", "model_dirty",
                 "model_drift", "model_sweep"):
        fields.pop(name)
    fields.update(model_decay=0.995, model_max_features=250, model_every=10, model_fast_steps=1000)
    values = header["values"]
    values["rapid.replay_rng"] = values.pop("rapid.replay_rngs")[0]
    for name in [n for n in members if n.startswith("state/rapid.") and n != "state/rapid.targets"]:
        members.pop(name)
    members["state/rapid.gram"] = np.zeros((1, 2, 81, 81))
    members["header"] = np.array(json.dumps(header))
    buffer = io.BytesIO()
    np.savez(buffer, **members)
    old = load_learner("old", buffer.getvalue())
    assert old.config.rapid == RapidConfig() and np.array_equal(old.theta, learner.theta)
    assert not old.rapid.has_model.any() and old.rapid.moves_count[0] == 0 and not hasattr(old.rapid, "gram")
    old.step(60)
    assert old.rapid.trusted.all()


def test_config_file_key_and_variant_token():
    data = config_to_dict(Config(rapid=RapidConfig()))
    assert data["learning"]["rapid"] is True
    assert config_from_dict(data).rapid == RapidConfig()
    assert "rapid" not in config_to_dict(Config())["learning"]
    with pytest.raises(ConfigError, match="learning.rapid must be true or false"):
        config_from_dict({"learning": {"rapid": 1}})
    name, config = parse_variant("rapid+relearn", Config())
    assert config.rapid == RapidConfig() and config.relearn == RelearnConfig()


@pytest.mark.parametrize("arm", ["arm3", "arm5", "xarm7"])
def test_self_model_fitted_from_moves_predicts_images_and_jacobians(arm):
    """From 60 commanded poses and their images alone, the chain of vmc.beyond.chain (fitted from a
    random chain) predicts where the cameras see the hand for new poses, and d image / dθ, to the
    precision of the arithmetic: for the 3-joint arm, the redundant 5-joint one and a 7-joint one."""
    from vmc.beyond import chain

    config = Config(arm=arm, seeds=(0,)) if arm != "xarm7" else gallery_config(arm, seeds=(0,))
    learner = Learner(config)
    prismatic = np.asarray(learner.world.arm.prismatic)
    rng = np.random.default_rng(1)
    L = learner.L
    theta = learner.theta[0][:60] + rng.normal(0, 0.05, (60, L))
    v = learner.world.move(theta)
    centre, scale = learner.w[0].mean(0), learner.w[0].std(0)
    seen = (v - centre) / scale
    fitted, cost = chain.fit_afresh(np.random.default_rng(2), prismatic, theta, seen, starts=3, good=0.02)
    test = learner.theta[0] + rng.normal(0, 0.02, (learner.N, L))
    X, dX = chain.forward(fitted.rot, fitted.shift, fitted.tip, prismatic, test, derivatives=True)
    image, dimage = chain.project(fitted.cams, X, derivatives=True)
    assert np.abs(image * scale + centre - learner.world.move(test)).max() < 1e-8
    e = np.eye(L) * 1e-6
    true = np.stack([(learner.world.move(test + e[i]) - learner.world.move(test - e[i])) / 2e-6 for i in range(L)], -1)
    jac = (dimage @ dX) * scale[:, None]
    assert np.abs(jac - true).max() < 1e-5 * np.abs(true).max()
    assert cost < 1e-20  # the moves' image errors: rounding


@pytest.mark.parametrize("prismatic", [[False] * 4, [True, False, False, False]], ids=["turning", "sliding"])
def test_the_chain_normalised_sees_what_it_saw(prismatic):
    """The gauge a fit is left in (the hands centred, with unit spread) changes no image; with a
    sliding joint, whose command is a length, the chain is only centred (once it was scaled too,
    and the Tiago's fitted model, with its torso lift, predicted nothing)."""
    from vmc.beyond import chain

    rng = np.random.default_rng(3)
    c = chain.Chain.random(rng, np.array(prismatic))
    c.cams = rng.standard_normal((2, 3, 4))
    c.cams[:, 2, 3] = 10.0
    theta = rng.normal(size=(50, 4))
    n = c.normalised(theta)
    assert np.abs(n.images(theta) - c.images(theta)).max() < 1e-12 * np.abs(c.images(theta)).max()
    X = chain.forward(n.rot, n.shift, n.tip, n.prismatic, theta)
    assert np.abs(X.mean(0)).max() < 1e-12
    if not any(prismatic):
        assert np.sqrt(((X - X.mean(0)) ** 2).sum(-1).mean()) == pytest.approx(1.0)


def test_the_chain_derivatives_are_its_differences():
    """dX/dθ and the fit's Jacobian (by the chain's and cameras' numbers) against central
    differences, on a random chain with a sliding joint."""
    from vmc.beyond import chain

    rng = np.random.default_rng(0)
    prismatic = np.array([False, True, False, False])
    c = chain.Chain.random(rng, prismatic)
    c.cams = rng.standard_normal((2, 3, 4))
    c.cams[:, 2, 3] = 10.0  # the points in front of both cameras
    theta, v = rng.normal(size=(7, 4)), rng.normal(size=(7, 4))
    r, J = c.residuals(theta, v, jacobian=True)
    eps, numeric = 1e-6, np.empty_like(J)
    for i in range(J.shape[1]):
        d = np.zeros(J.shape[1])
        d[i] = eps
        plus, minus = c.moved(d), c.moved(-d)
        plus.cams, minus.cams = c.cams + d[27:].reshape(2, 3, 4), c.cams - d[27:].reshape(2, 3, 4)  # unnormalised
        numeric[:, i] = (plus.residuals(theta, v) - minus.residuals(theta, v)) / (2 * eps)
    assert np.abs(J - numeric).max() < 1e-7 * np.abs(J).max()
    X, dX = chain.forward(c.rot, c.shift, c.tip, prismatic, theta, derivatives=True)
    step = np.eye(4) * eps
    numeric = np.stack([(chain.forward(c.rot, c.shift, c.tip, prismatic, theta + step[i])
                         - chain.forward(c.rot, c.shift, c.tip, prismatic, theta - step[i])) / (2 * eps)
                        for i in range(4)], -1)
    assert np.abs(dX - numeric).max() < 1e-7 * np.abs(dX).max()


def test_a_redundant_arm_learns_as_fast_with_its_self_model():
    """The 5-joint arm's self-model has 6 numbers a joint (vmc.beyond.chain), fitted as the 3-joint
    arm's is. Measured (4 seeds, 1000 targets, `vmc curve --arm arm5 --rapid`): median 0.0057, worst
    0.0078 after 100 steps; 0.0018 / 0.0027 after 200, where vmc's rule is at 0.10 and 0.08 (and first
    below 1 % after 2300 steps). Asserted: every seed below 1 % (0.007) after 200 steps, the median
    below 0.3 % (0.0021) — the issue's targets are 200 and 500 movements."""
    learner = Learner(Config(arm="arm5", rapid=RapidConfig(), seeds=(0, 1, 2, 3)))
    learner.step(200)
    e = positioning_error(learner, 1000, corrections=1)[:, 1]
    assert e.max() < 0.007 and np.median(e) < 0.0021
    assert learner.rapid.trusted.all() and not learner.rapid.restarts


def test_with_image_noise_the_model_measures_the_noise_and_is_trusted():
    """512-pixel cameras, centroids to 1/10 px, Gaussian noise 0.3 px: the fit's own error per image
    coordinate is the sensors' noise (measured within 2 % of sqrt(0.3² + 0.1²/12) px in 4 seeds), the
    model is trusted, and after 300 steps the error is below 1 % in every seed (measured: median
    0.0025, worst 0.0029, where vmc's rule is at 0.044 and first below 1 % after 2400 steps)."""
    from vmc.world.sensors import SensorModel

    learner = Learner(Config(rapid=RapidConfig(), seeds=(0, 1, 2, 3), sensors=(SensorModel(512, "centroid", 0.3),) * 2))
    learner.step(300)
    pixel = np.array([s.pixel for s in learner.world.sensors.sensors for _ in range(2)])
    per_coordinate = np.sqrt(0.3 ** 2 + 0.1 ** 2 / 12) * pixel / learner.rapid.scale  # (K, 4), in image spreads
    expected = np.sqrt((per_coordinate ** 2).mean(1))
    assert np.all(np.abs(learner.rapid.noise / expected - 1) < 0.1)
    assert learner.rapid.trusted.all() and not learner.rapid.restarts
    e = positioning_error(learner, 1000, corrections=1)[:, 1]
    assert e.max() < 0.007


def test_rapid_reaches_one_percent_within_300_movements_on_8_seeds():
    """8 seeds, 300 movements (a learning step: the gross move and one correction, nothing more).

    Measured (docs/curves/arm3-rapid): median 0.00112, worst seed 0.00164 after 300 steps (issue 15's
    version: 0.00127, 0.00159), where vmc's rule is at 0.047; asserted: the median below 0.3 % of
    the work space (0.0021, asked for by 1000 movements), every seed below 1 % (0.007, asked for by
    300) and below 0.5 % (0.0035: twice the worst measured)."""
    learner = Learner(Config(rapid=RapidConfig(), seeds=tuple(range(8))))
    learner.step(300)
    e = positioning_error(learner, 1000, corrections=1)[:, 1]
    assert np.median(e) < 0.0021 and e.max() < 0.007 and e.max() < 0.0035
    assert learner.rapid.trusted.all() and not learner.diverged.any()


@pytest.mark.slow
@pytest.mark.parametrize("sensor", [None, "512:centroid:0.3"], ids=["ideal", "noisy"])
def test_no_false_restart_in_ten_thousand_steps(sensor):
    """8 seeds, 10 000 steps of normal learning (no change of the world), ideal cameras and 512-pixel
    ones with 0.3 px noise: no trusted model ever misses a move by more than it may (a restart),
    every model trusted at the end, and every seed's error below vmc's rule's final there (ideal:
    0.00091; with the noise: 0.0031, docs/curves/sensors)."""
    from vmc.world.sensors import parse_sensor

    sensors = None if sensor is None else (parse_sensor(sensor),) * 2
    learner = Learner(Config(rapid=RapidConfig(), seeds=tuple(range(8)), sensors=sensors))
    learner.step(10_000)
    assert learner.rapid.restarts == [] and learner.rapid.trusted.all() and not learner.diverged.any()
    e = positioning_error(learner, 1000, corrections=1)[:, 1]
    assert e.max() < (0.00091 if sensor is None else 0.0031)


@pytest.mark.slow
def test_rapid_is_below_a_third_of_a_percent_after_a_thousand_movements():
    """Measured (8 seeds, 1000 targets; docs/curves/arm3-rapid): median 0.00069, worst seed 0.00085
    after 1000 steps, where vmc's rule is at 0.020 (and first below 1 % after 2200 steps)."""
    learner = Learner(Config(rapid=RapidConfig(), seeds=tuple(range(8))))
    learner.step(1000)
    e = positioning_error(learner, 1000, corrections=1)[:, 1]
    assert np.median(e) < 0.0021 * 0.6 and e.max() < 0.0021
    assert not learner.diverged.any() and not learner.rapid.restarts


def test_compare_table_counts_movements_to_one_and_a_third_percent():
    config = Config(rapid=RapidConfig(), seeds=(0, 1))
    result = run_variant(config, steps=200, change=Change("none"), eval_every=50, eval_targets=300, name="rapid")
    median, last = movements_to(result.curve, 0.05)  # 5 %: within 200 steps for every seed
    assert 0 < median <= last <= 200
    assert np.isnan(movements_to(result.curve, 0.0001)[0])
    text = table([result])
    header, _, row = text.split("\n")[:3]
    assert "| movements to 1 % | movements to 0.3 % |" in header
    assert row.startswith("| rapid | ")


def test_command_line_flag_and_compare_columns(tmp_path, capsys):
    from vmc.cli import build_parser, config_from_args, main

    args = build_parser().parse_args(["curve", "--out", str(tmp_path), "--rapid"])
    assert config_from_args(args, (0,)).rapid == RapidConfig()
    assert config_from_args(build_parser().parse_args(["curve", "--out", str(tmp_path)]), (0,)).rapid is None
    code = main(["compare", "book", "rapid", "--out", str(tmp_path / "cmp"), "--seeds", "1", "--steps", "100",
                 "--change", "none", "--eval-targets", "30", "--lattice", "3x4x2", "--eval-every", "50",
                 "--no-plot", "--quiet"])
    assert code == 0
    out = capsys.readouterr().out
    assert "movements to 1 %" in out and "| rapid |" in out


def test_a_diverged_network_keeps_its_poses():
    learner = Learner(Config(rapid=RapidConfig(), seeds=(0, 1)))
    learner.step(3)
    learner.diverged_at[1] = learner.t  # as the learner's guard marks it
    learner.A[1] = np.nan  # its estimates exploded
    frozen = learner.theta[1].copy()
    learner.step(2)
    assert np.array_equal(learner.theta[1], frozen) and np.isfinite(learner.theta[0]).all()


def test_nanmedian_rows_is_numpys_nanmedian():
    import warnings

    from vmc.beyond.rapid import nanmedian_rows

    rng = np.random.default_rng(0)
    for _ in range(2000):
        x = rng.normal(size=(int(rng.integers(1, 9)), 50)) * 10.0 ** rng.integers(-5, 5)
        x[rng.random(x.shape) < rng.random()] = np.nan  # from none to all of a row missing
        if rng.random() < 0.2:
            x[rng.random(x.shape) < 0.05] = rng.choice([np.inf, -np.inf])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            expected = np.nanmedian(x, axis=1)
        assert np.array_equal(nanmedian_rows(x), expected, equal_nan=True)
