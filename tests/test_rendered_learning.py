"""Learning from pictures: the rendered sensor in the learner, its rule for what it does not see,
its runs, maps, configuration files, command line and the app's pictures (docs/cameras.md)."""

import numpy as np
import pytest

from vmc import Config, Learner, World, positioning_error
from vmc.world.rendered import RenderedSensor, RenderedWorld

RENDERED = Config(rendered=RenderedSensor())


@pytest.fixture(scope="module")
def world():
    return World.from_config(RENDERED)


def test_a_rendered_config_makes_a_world_that_sees_pictures(world):
    assert isinstance(world, RenderedWorld)
    learner = Learner(RENDERED, world=world)
    assert learner.kernel_reason == "only the ideal cameras of vmc.world.world.World are compiled"


def test_networks_in_lockstep_see_what_each_would_alone():
    """Three seeds together, and seed 2 alone, bit for bit: the pictures of one network do not depend
    on the others' (nor do their redrawn targets, drawn from each network's own generator)."""
    together = Learner(RENDERED.with_seeds((0, 1, 2)))
    alone = Learner(RENDERED.with_seeds((2,)))
    together.step(150)
    alone.step(150)
    for name in ("w", "theta", "A", "pose", "redrawn_count", "unseen_count"):
        assert np.array_equal(getattr(together, name)[2], getattr(alone, name)[0]), name
    assert np.array_equal(positioning_error(together, 100)[2], positioning_error(alone, 100)[0])


def test_a_rendered_run_converges():
    """A short real run: 2500 steps of one network reach the analytic sensor's error of that stage
    (the README's run: 0.0088 at 2000 and 0.0022-0.0024 at 4000 steps for both), with a margin."""
    learner = Learner(RENDERED)
    start = positioning_error(learner, 300)[0, 1]
    learner.step(2500)
    error = positioning_error(learner, 300)[0, 1]
    assert start > 0.1 and error < 0.01
    assert 0 < learner.redrawn_count[0] < 0.1 * 2500  # the arm hid some targets, not most
    assert learner.unseen_count[0] < 0.05 * 2500


class HalfBlind(World):
    """Ideal cameras that, once `blind` is set, miss the first ("gross") or the second ("corrective")
    move they are shown."""

    blind = None

    def move(self, theta, network=None, measure=False):
        v = super().move(theta, network, measure)
        if self.blind is not None:
            self.calls = getattr(self, "calls", 0) + 1
            if (self.calls == 1) == (self.blind == "gross"):
                v = np.full_like(v, np.nan)
        return v


@pytest.mark.parametrize("blind_gross", [False, True])
def test_an_unseen_move_teaches_only_what_it_can(blind_gross):
    """Corrective move unseen: θ_r learns from the gross move (θ* needs only v_i), A_r nothing (A* needs
    Δv). Gross move unseen: no correction is made, θ_r and A_r learn nothing. The input map learns
    from the target either way, and the step is counted."""
    config = Config()
    base = World.from_config(config)
    learner = Learner(config, world=HalfBlind(base.arm, base.cameras, base.workspace))
    learner.world.blind = "gross" if blind_gross else "corrective"
    before = {name: getattr(learner, name).copy() for name in ("w", "theta", "A")}
    learner.step(1, kernel=False)
    assert learner.unseen_count[0] == 1
    assert not np.array_equal(learner.w, before["w"])
    assert np.array_equal(learner.A, before["A"])
    assert np.array_equal(learner.theta, before["theta"]) == blind_gross
    assert np.isfinite(learner.pose).all()


def test_a_rendered_learner_saves_and_loads_and_goes_on_alike(tmp_path, world):
    from vmc.io.maps import load_learner, save_learner

    learner = Learner(RENDERED.with_seeds((0, 1)))
    learner.step(120)
    path = save_learner(learner, tmp_path / "rendered.npz")
    loaded = load_learner(path)
    assert isinstance(loaded.world, RenderedWorld) and loaded.config.rendered == RENDERED.rendered
    assert np.array_equal(loaded.pose, learner.pose) and np.array_equal(loaded.redrawn_count, learner.redrawn_count)
    assert np.allclose(loaded.world.arm.tip, learner.world.arm.tip, atol=1e-15)  # the marker not put on twice
    one = load_learner(path, network=1)
    for other in (learner, loaded, one):
        other.step(40)
    for name in ("w", "theta", "A", "pose", "redrawn_count"):
        assert np.array_equal(getattr(loaded, name), getattr(learner, name)), name
        assert np.array_equal(getattr(one, name)[0], getattr(learner, name)[1]), name


def test_the_toml_file_takes_rendered_cameras_and_writes_them_back(tmp_path):
    from vmc.core.checks import ConfigError
    from vmc.io.config_file import config_to_toml, load_config

    path = tmp_path / "r.toml"
    path.write_text("[rendered]\npixels = 1024\nmarker = 0.006\n")
    config = load_config(path)
    assert config.rendered == RenderedSensor(pixels=1024, marker=0.006)
    path.write_text(config_to_toml(config))
    assert load_config(path) == config
    for bad, words in (("[rendered]\npixels = 10\n", "rendered pixels must be >= 16"),
                       ("[rendered]\nmarkr = 0.01\n", "rendered.markr is not a known key"),
                       ("[rendered]\n[sensors]\ncamera1 = {pixels = 64}\n", None)):
        path.write_text(bad)
        if words is None:
            continue
        with pytest.raises(ConfigError, match=words):
            load_config(path)


def test_sensors_and_rendered_cameras_together_are_refused():
    from vmc.core.checks import ConfigError
    from vmc.world.sensors import SensorModel

    with pytest.raises(ConfigError, match="either sensors .* or rendered cameras"):
        Config(sensors=(SensorModel(), SensorModel()), rendered=RenderedSensor())


def test_the_variants_and_the_sensor_flag_name_rendered_cameras():
    from vmc.experiments.variants import parse_variant

    name, config = parse_variant("relearn+rendered:1024:0.006", Config())
    assert config.rendered == RenderedSensor(pixels=1024, marker=0.006) and config.relearn is not None
    assert parse_variant("rendered", Config())[1].rendered == RenderedSensor()
    assert parse_variant("rendered:512+sensor:512", Config())[1].rendered is None  # the last sensor wins


def test_vmc_curve_reports_what_the_cameras_did_not_see(tmp_path, capsys):
    from vmc.cli import main

    assert main(["curve", "--sensor", "rendered:512", "--seeds", "1", "--steps", "300", "--eval-every", "300",
                 "--eval-targets", "100", "--no-plot", "--quiet", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "targets drawn again (a camera did not see them):" in out
    assert "learning steps with a move the cameras did not see:" in out
    assert main(["curve", "--sensor", "rendered:64", "--seeds", "1", "--steps", "10", "--no-plot", "--quiet",
                 "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "use more pixels or a larger marker" in err


@pytest.mark.parametrize("variant", ["relearn", "rapid"])
def test_fast_relearning_and_rapid_learning_run_with_rendered_cameras(variant):
    from vmc.experiments.variants import parse_variant

    config = parse_variant(f"{variant}+rendered", Config())[1]
    learner = Learner(config)
    learner.step(60)
    assert np.isfinite(positioning_error(learner, 50)).all()


def test_the_cameras_live_picture(world):
    from vmc.experiments.camera_view import camera_picture

    learner = Learner(RENDERED, world=world)
    fresh = camera_picture(learner, 0, (320, 240))
    assert fresh.shape == (240, 320, 3) and fresh.dtype == np.uint8
    learner.step(30)
    for camera in (0, 1):
        picture = camera_picture(learner, camera, (200, 160))
        green = (picture[..., 1] > 200) & (picture[..., 0] < 120) & (picture[..., 2] < 120)
        magenta = (picture[..., 0] > 200) & (picture[..., 2] > 200) & (picture[..., 1] < 120)
        assert green.sum() >= 5 and magenta.sum() >= 3  # the marker (ring and ball) and the target (cross and ball)
        bare = camera_picture(learner, camera, (200, 160), overlays=False)
        assert (picture != bare).any()
    ideal = Learner(Config())
    ideal.step(10)
    assert camera_picture(ideal, 1, (64, 64)).shape == (64, 64, 3)  # ideal cameras get pictures too
    for bad in ({"camera": 2}, {"size": (4, 4)}, {"size": (640.5, 480)}, {"network": 1}):
        with pytest.raises(ValueError):
            camera_picture(learner, **{"camera": 0, **bad})


def test_the_compiled_rule_learns_the_same_from_a_corrective_move_no_camera_saw():
    """With ideal cameras too, a corrective move can leave a camera's view (behind a camera above the
    box): θ_r still learns from the gross move, A_r not — in the compiled kernel as in the NumPy rule."""
    from vmc import PinholeCamera, StereoPair
    from vmc.model.learner import compiled_kernel

    if compiled_kernel() is None:
        pytest.skip("numba is not installed")
    above = PinholeCamera(position=(0.45, 0.0, 0.5), look_at=(0.3, 0.0, 0.0))
    config = Config(cameras=StereoPair((above, Config().cameras.cameras[1])))
    x = np.array([0.3, 0.1, 0.1])
    results = []
    for compiled in (True, False):
        learner = Learner(config)
        assert learner.kernel_reason is None
        u = learner.world.look(x[None])[0]
        learner.w[:] = u  # the gross move is θ_s itself
        theta_s = np.array([0.2, 0.8, 1.2])
        learner.theta[:] = theta_s
        d = u - learner.world.move(theta_s[None])[0]
        learner.A[:] = np.outer(-theta_s, d) / (d @ d)  # the corrective move goes to θ = 0: straight up
        assert np.isnan(learner.world.move(np.zeros((1, 3)))[0, :2]).all()  # behind the camera above the box
        before = learner.A.copy()
        learner.learn_at(x) if compiled else learner._step(x[None].copy())
        assert learner.unseen_count[0] == 1 and np.array_equal(learner.A, before)
        assert not np.allclose(learner.theta, theta_s)
        results.append(learner)
    assert np.allclose(results[0].theta, results[1].theta, atol=1e-12)
    assert np.allclose(results[0].w, results[1].w, atol=1e-12)


def test_the_benchmark_prints_its_table(capsys):
    """benchmarks/rendered_cameras.py (docs/cameras.md's tables): a row of speed and bias, cut short."""
    import importlib.util
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "rendered_cameras.py"
    spec = importlib.util.spec_from_file_location("rendered_cameras", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main(["--arms", "arm3", "--only", "speed,bias", "--speed-steps", "30", "--bias-views", "60"])
    out = capsys.readouterr().out.splitlines()
    assert out[1].startswith("| arm | steps/s rendered | ideal (compiled) | ideal (NumPy rule) | bias median")
    row = [cell.strip() for cell in out[3].strip("|").split("|")]
    assert row[0] == "arm3" and all(float(x) > 0 for x in row[1:4])
    median, high = (float(x) for x in row[4].split("/"))
    assert 0 < median <= high < 1.0
