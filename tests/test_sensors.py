"""The sensor model: pixels, quantisation to pixel centres or centroid precision, image noise."""

import numpy as np
import pytest

from vmc import Config, ConfigError, Learner, World, positioning_error
from vmc.world.sensors import SensorArray, SensorModel, parse_sensor


def test_center_mode_reports_pixel_centres():
    s = SensorModel(pixels=10, mode="center", half_width=1.0)  # pixels 0.2 wide, edges at -1, -0.8, ...
    uv = np.array([[0.05, -0.93], [0.0, 0.19999], [-0.61, 0.79]])
    q = s.quantise(uv)
    assert np.allclose(q, [[0.1, -0.9], [0.1, 0.1], [-0.7, 0.7]])
    # every reported coordinate is a pixel centre, within half a pixel of the truth
    cells = (q + 1.0) / 0.2 - 0.5
    assert np.allclose(cells, np.round(cells))
    assert np.all(np.abs(q - uv) <= 0.1 + 1e-12)


def test_centroid_mode_quantises_to_a_fraction_of_a_pixel():
    s = SensorModel(pixels=100, mode="centroid", centroid_precision=0.1, half_width=0.5)
    assert s.pixel == pytest.approx(0.01) and s.step == pytest.approx(0.001)
    uv = np.random.default_rng(0).uniform(-0.49, 0.49, (5000, 2))
    q = s.quantise(uv)
    assert np.max(np.abs(q - uv)) <= 0.0005 + 1e-12
    assert len(np.unique(np.round(q[:, 0], 9))) > 500  # far more levels than the 100 pixels


def test_points_off_the_sensor_are_not_seen():
    s = SensorModel(pixels=8, half_width=0.1)
    q = s.quantise(np.array([[0.05, 0.0], [0.11, 0.0], [0.0, -0.2], [np.nan, 0.0]]))
    assert np.all(np.isfinite(q[0])) and np.all(np.isnan(q[1:]))


def test_noise_has_the_given_standard_deviation_in_pixels():
    s = SensorModel(pixels=1000, mode="exact", noise_std=0.5, half_width=1.0)  # 0.002 per pixel
    uv = np.zeros((20000, 2))
    out = s.read(uv, np.random.default_rng(1))
    assert np.std(out) == pytest.approx(0.5 * 0.002, rel=0.03)
    assert abs(np.mean(out)) < 5e-5


def test_the_world_applies_the_sensors_to_everything_the_learner_sees():
    config = Config(sensors=(SensorModel(pixels=64), SensorModel(pixels=256, mode="centroid")))
    world = World.from_config(config)
    s1, s2 = world.sensors.sensors
    # fitted to the work space's image with the margin: ±0.1 in camera 1, ±0.015 in camera 2 (docs/model.md §1)
    ideal = World.from_config(Config())
    pts = config.workspace.sample(np.random.default_rng(2), 500)
    u_true = ideal.look(pts)
    assert s1.half_width == pytest.approx(1.25 * np.max(np.abs(ideal.cameras.cameras[0].project(
        np.concatenate([config.workspace.corners(), pts])))), rel=0.05)
    u = world.look(pts)
    for c, s in ((0, s1), (1, s2)):
        cells = (u[:, 2 * c:2 * c + 2] + s.half_width) / s.step - 0.5
        assert np.allclose(cells, np.round(cells), atol=1e-6)
        assert np.max(np.abs(u[:, 2 * c:2 * c + 2] - u_true[:, 2 * c:2 * c + 2])) <= s.step / 2 + 1e-12
    theta = np.array([[0.1, 0.6, 1.2]])
    v = world.move(theta)
    assert np.allclose(v, s1.quantise(ideal.move(theta)[:, :2]).tolist()[0] + s2.quantise(ideal.move(theta)[:, 2:]).tolist()[0])


def test_without_sensors_the_world_is_the_ideal_pinhole():
    world = World.from_config(Config())
    pts = np.random.default_rng(3).uniform(0.1, 0.3, (10, 3))
    assert world.sensors is None
    assert np.array_equal(world.look(pts), world.cameras.see(pts))


def test_bad_sensor_values_are_refused_in_one_line():
    for kwargs in ({"pixels": 1}, {"mode": "blur"}, {"noise_std": -1}, {"centroid_precision": 2},
                   {"half_width": 0}, {"pixels": 10.5}):
        with pytest.raises(ConfigError) as err:
            SensorModel(**kwargs)
        assert "\n" not in str(err.value)
    with pytest.raises(ConfigError):
        Config(sensors=(SensorModel(),))
    with pytest.raises(ConfigError):
        Config(sensors=("512", None))
    with pytest.raises(ConfigError):
        parse_sensor("many:center")
    assert parse_sensor("1024:centroid:0.3") == SensorModel(1024, "centroid", 0.3)


def test_learning_converges_through_coarse_cameras():
    # 512 pixels: a pixel of camera 1 spans about 0.004 of the work space at its middle
    config = Config(seeds=(0, 1), sensors=(SensorModel(512), SensorModel(512)))
    learner = Learner(config)
    before = positioning_error(learner, 300)[:, 1]
    learner.step(2500)
    after = positioning_error(learner, 300)[:, 1]
    assert np.all(after < 0.2 * before) and np.all(after < 0.02)


def test_each_network_sees_its_own_noise_whichever_networks_learn_beside_it():
    """Network k's noise comes from its seed alone: the images of seeds (0, 5) in lockstep are, row
    by row, those of each seed alone, for the K networks' images at once or one network's."""
    sensor = SensorModel(pixels=512, mode="exact", noise_std=0.5)
    points = Config().workspace.sample(np.random.default_rng(3), 7)
    both = World.from_config(Config(seeds=(0, 5), sensors=(sensor, sensor)))
    alone = [World.from_config(Config(seeds=(s,), sensors=(sensor, sensor))) for s in (0, 5)]
    together = both.look(np.stack([points, points]))  # (K, M, 4): row k network k's
    for k, world in enumerate(alone):
        assert np.array_equal(together[k], world.look(points[None])[0])
        assert np.array_equal(both.look(points, network=k), world.look(points, network=0))
    assert not np.array_equal(together[0], together[1])  # two seeds, two noises
    with pytest.raises(ValueError, match=r"noisy sensors need one row of images per network \(2\), got shape \[7, 4\]"):
        both.look(points)  # (M, 3) points without a network named: whose images are they?


def test_measuring_never_changes_what_a_noisy_learner_learns():
    """The evaluation's looks draw from a noise stream of their own: evaluating every 50 steps or
    never, the networks learn the same."""
    sensor = SensorModel(pixels=512, mode="centroid", noise_std=0.3)
    config = Config(seeds=(0, 1), lattice_shape=(3, 4, 2), sensors=(sensor, sensor))
    measured, plain = Learner(config), Learner(config)
    for _ in range(4):
        positioning_error(measured, 50)
        measured.reach([0.3, 0.0, 0.1], network=1)
        measured.step(50)
    plain.step(200)
    for name in ("w", "theta", "A"):
        np.testing.assert_array_equal(getattr(measured, name), getattr(plain, name), err_msg=name)
