"""TOML configuration files: the schema, round trips, the examples, and one clear line per bad field."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vmc import Config, ConfigError, Learner, RobotModelError, Schedules, positioning_error
from vmc.io.config_file import config_to_toml, load_config

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _write(tmp_path, text: str, name: str = "c.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _error(tmp_path, text: str, *, check: bool = False) -> str:
    path = _write(tmp_path, text)
    with pytest.raises((ConfigError, RobotModelError)) as info:
        load_config(path, check=check)
    message = str(info.value)
    assert "\n" not in message and "c.toml" in message, message
    return message


def test_an_empty_file_is_the_book_setup(tmp_path):
    assert load_config(_write(tmp_path, ""), check=False) == Config()


def test_every_table_is_read(tmp_path):
    config = load_config(_write(tmp_path, """
[arm]
urdf = "arm5"
extension = 0.04
[scene.workspace]
low = [0.12, -0.3, 0.0]
high = [0.45, 0.3, 0.2]
[scene.camera2]
position = [0.3, 1.2, 0.3]
look_at = [0.3, 0.0, 0.1]
focal_length = 0.04
[lattice]
shape = [5, 8, 3]
[schedules]
t_max = 5000
sigma_out = { initial = 0.0, final = 0.0 }
eps = { final = 0.01 }
[init]
kind = "book"
a_range = 0.17
[learning]
metric = "euclidean"
max_theta_step = false
min_delta_v = 1e-6
seeds = [4, 5]
"""))
    assert config.arm == "arm5" and config.extension == 0.04
    assert config.workspace.low == (0.12, -0.3, 0.0) and config.workspace.high == (0.45, 0.3, 0.2)
    assert config.cameras.cameras[0] == Config().cameras.cameras[0]
    assert config.cameras.cameras[1].focal_length == 0.04
    assert config.lattice_shape == (5, 8, 3) and config.seeds == (4, 5)
    assert config.schedules.sigma_out(123) == 0.0
    assert config.schedules.eps.final == 0.01 and config.schedules.eps.initial == 1.0
    assert config.schedules.sigma.t_max == 5000
    assert config.init.kind == "book" and config.init.a_scale == 0.17
    assert config.metric == "euclidean" and config.max_theta_step is None and config.min_delta_v == 1e-6


def test_toml_round_trip(tmp_path):
    config = Config(arm="arm5", lattice_shape=(3, 4, 5), seeds=(2, 7), max_theta_step=None,
                    schedules=Schedules.from_values(t_max=3000, sigma_out_initial=1.5))
    assert load_config(_write(tmp_path, config_to_toml(config)), check=False) == config


def test_relative_urdf_paths_are_next_to_the_file(tmp_path):
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "mine.urdf").write_text((EXAMPLES / "big_arm.urdf").read_text())
    config = load_config(_write(tmp_path, '[arm]\nurdf = "robots/mine.urdf"\n'), check=False)
    assert Path(config.arm) == tmp_path / "robots" / "mine.urdf"


def test_the_big_arm_example_learns_like_the_book_arm_at_its_scale():
    big = load_config(EXAMPLES / "big_arm.toml", seeds=(0,))
    assert big.workspace.length == pytest.approx(2.5 * Config().workspace.length)
    small = dict(lattice_shape=(4, 6, 2), schedules=Schedules().with_t_max(600))
    a, b = Learner(Config(seeds=(0,), **small)), Learner(big.replace(**small))
    a.step(100)
    b.step(100)
    # The scaled scene looks the same to the cameras, so the big arm learns the same maps and its
    # errors are 2.5 times the book arm's -- up to rounding, which learning amplifies slowly
    # (measured: 1e-5 relative at 100 steps, a few % by 600).
    assert np.abs(a.theta - b.theta).max() < 1e-6
    ea, eb = positioning_error(a, 300, 1)[0], positioning_error(b, 300, 1)[0]
    np.testing.assert_allclose(eb, 2.5 * ea, rtol=1e-3)


def test_the_auto_scene_example_loads_a_reachable_scene():
    config = load_config(EXAMPLES / "slider.toml")
    assert config.arm.endswith("slider.urdf") and config.ee_link == "tool"
    assert config.workspace != Config().workspace and config.schedules.eps.t_max == 3000


def test_auto_can_be_switched_on_from_outside(tmp_path):
    path = _write(tmp_path, '[arm]\nurdf = "arm3"\n')
    config = load_config(path, auto=True)
    np.testing.assert_allclose(config.workspace.low, Config().workspace.low, atol=2e-3)


# One line per bad field: (TOML text, what the message must say). docs/bad-input.md lists these.
BAD_FIELDS = [
    ("[arm]\nurdf = 3\n", "arm.urdf must be a non-empty string, got 3"),
    ("[arm]\nextension = nan\n", "arm.extension must be a finite number, got nan"),
    ("[arm]\nextension = \"long\"\n", "arm.extension must be a number, got 'long'"),
    ("[lattice]\nshape = [7, 12]\n", "lattice.shape must be three whole numbers like [7, 12, 4], got [7, 12]"),
    ("[lattice]\nshape = [7, 0, 4]\n", "lattice.shape[1] must be in [1, 64], got 0"),
    ("[lattice]\nshape = [7, -12, 4]\n", "lattice.shape[1] must be in [1, 64], got -12"),
    ("[lattice]\nshape = [7, 12.5, 4]\n", "lattice.shape[1] must be a whole number, got 12.5"),
    ("[lattice]\nshape = [64, 64, 2]\n", "lattice.shape must have at most 4096 nodes in all, got 8192"),
    ("[schedules]\nt_max = 0\n", "schedules.t_max must be > 0, got 0"),
    ("[schedules]\neps = { initial = 1.5 }\n", "schedules.eps.initial must be in [0, 1], got 1.5"),
    ("[schedules]\nsigma = { initial = -1.0 }\n", "schedules.sigma.initial must be in [0, 1000], got -1.0"),
    ("[schedules]\nsigma_out = { initial = 2.0, final = 0.0 }\n", "sigma_out: initial and final must both be > 0, or both 0"),
    ("[schedules]\neps = 0.5\n", "schedules.eps must be a table, got 0.5"),
    ("[schedules]\neps = { start = 0.5 }\n", "schedules.eps.start is not a known key (known here: final, initial, t_max)"),
    ("[init]\nkind = \"random\"\n", "init.kind must be one of 'workspace', 'book', got 'random'"),
    ("[init]\na_range = -1\n", "init.a_range must be in [0, 1000000], got -1"),
    ("[learning]\nmetric = \"manhattan\"\n", "learning.metric must be one of 'balanced', 'euclidean', got 'manhattan'"),
    ("[learning]\nmax_theta_step = 0\n", "learning.max_theta_step must be > 0, got 0"),
    ("[learning]\nmax_theta_step = true\n", "learning.max_theta_step must be a number > 0 (radians) or false"),
    ("[learning]\nseeds = []\n", "learning.seeds must be a list of 1 to 64 whole numbers >= 0"),
    ("[learning]\nseeds = [1, -2]\n", "learning.seeds[1] must be in [0, 4294967295], got -2"),
    ("[learning]\nseeds = [true]\n", "learning.seeds[0] must be a number, got True"),
    # A bare number: `--seeds 3` is three networks, the one seed 3 to Config; once silently the latter.
    ("[learning]\nseeds = 3\n", "learning.seeds must be a list of seeds, got the number 3: [3] for one network of "
                                 "seed 3, or [0, 1, 2] for 3 networks (as --seeds 3 makes)"),
    ("[learning]\nseeds = 1\n", "[1] for one network of seed 1, or [0] for 1 network (as --seeds 1 makes)"),
    ("[learning]\nmin_delta_v = -1e-9\n", "learning.min_delta_v must be in [0, 1], got -1e-09"),
    ("[scene]\nauto = 1\n", "scene.auto must be true or false, got 1"),
    ("[scene.workspace]\nlow = [0, 0, 0]\n", "scene.workspace.high is missing (give both low and high)"),
    ("[scene.workspace]\nlow = [0.1, 0, 0]\nhigh = [0.5, 0.3]\n", "scene.workspace.high must be 3 numbers like [0.1, 0.2, 0.3], got [0.5, 0.3]"),
    ("[scene.workspace]\nlow = [0.5, 0, 0]\nhigh = [0.1, 0.3, 0.2]\n", "scene.workspace.high[0] must exceed low[0] = 0.5, got 0.1"),
    ("[scene.workspace]\nlow = [0.1, 0, 0]\nhigh = [0.5, inf, 0.2]\n", "scene.workspace.high[1] must be a finite number, got inf"),
    ("[scene.camera1]\nposition = [0.7, 0, 0.12]\n", "scene.camera1.look_at is missing"),
    ("[scene.camera1]\nposition = [0.7, 0, 0.12]\nlook_at = [0.1, 0, 0]\nfocal_length = -0.05\n",
     "scene.camera1.focal_length must be > 0, got -0.05"),
    ("[scene.camera1]\nposition = [0.7, 0, 0.12]\nlook_at = [0.7, 0, 0.12]\n", "scene.camera1: camera look_at (0.7, 0.0, 0.12) equals its position"),
    ("[scene.camera1]\nposition = [0.7, 0, 0.12]\nlook_at = [0.7, 0, 0]\n", "scene.camera1: camera up (0.0, 0.0, 1.0) is parallel to its viewing direction"),
    ("[scene.camera1]\nposition = [0.3, 0, 0.1]\nlook_at = [1, 0, 0.1]\n", "cannot see the whole work space"),
    ("[scene.camera3]\nposition = [0.3, 0, 0.1]\n", "scene.camera3 is not a known key"),
    ("[arm]\nurdf = \"arm3\"\nee_link = \"hand\"\n", None),  # checked below (needs the arm loaded)
    ("[robot]\nurdf = \"arm3\"\n", "robot is not a known key (known here: arm, gas, init, lattice, learning, relearn, rendered, scene, schedules, sensors)"),
    ("[arm]\nurdf = \"arm3\"\nlenght = 2\n", "arm.lenght is not a known key (known here: ee_link, extension, urdf)"),
    ("lattice = [7, 12, 4]\n", "lattice must be a table, got [7, 12, 4]"),
    ("[lattice\nshape = [7, 12, 4]\n", "not valid TOML"),
]


@pytest.mark.parametrize("text, expected", [case for case in BAD_FIELDS if case[1] is not None])
def test_each_bad_field_gets_one_line_naming_it(tmp_path, text, expected):
    assert expected in _error(tmp_path, text)


@pytest.mark.parametrize("text, expected", [
    ('[arm]\nurdf = "arm3"\nee_link = "hand"\n', "end-effector link 'hand' not in URDF 'arm3'"),
    ('[arm]\nurdf = "nowhere.urdf"\n', "URDF file not found: nowhere.urdf"),
    ('[arm]\nurdf = "arm3"\nextension = -0.4\n', "arm.extension must be > -0.33 (the last segment is 0.33 long), got -0.4"),
    ("[init]\ntheta_low = [0, 0]\n", "init.theta_low must have 3 values (one per joint), got 2"),
    ("[scene.workspace]\nlow = [0.3, -0.35, 0.0]\nhigh = [0.65, 0.35, 0.23]\n",
     "the arm cannot reach 16 % of the scene.workspace (0.3, -0.35, 0.0)..(0.65, 0.35, 0.23)"),
    ("[scene.camera2]\nposition = [0.7, 0.0, 0.12]\nlook_at = [0.3, 0.0, 0.1]\n", "along the same line of sight"),
])
def test_scene_and_arm_problems_are_named(tmp_path, text, expected):
    assert expected in _error(tmp_path, text, check=True)


def test_files_that_cannot_be_read(tmp_path):
    with pytest.raises(ConfigError, match="config file not found"):
        load_config(tmp_path / "missing.toml")
    with pytest.raises(ConfigError, match="is a folder"):
        load_config(tmp_path)
    (tmp_path / "binary.toml").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(tmp_path / "binary.toml")


def test_every_config_field_round_trips_through_toml(tmp_path):
    """Sensor model, fast re-learning, the input map and the gas too: TOML expresses every field."""
    from vmc.beyond.neural_gas import GasConfig
    from vmc.beyond.relearn import RelearnConfig
    from vmc.world.sensors import SensorModel

    config = Config(seeds=(0, 3), sensors=(SensorModel(1024, "centroid", 0.3), None),
                    relearn=RelearnConfig(window=30), input_map="gas", lattice_shape=(50, 1, 1),
                    gas=GasConfig(lambda_initial=20.0), null_space_explore=0.1)
    assert load_config(_write(tmp_path, config_to_toml(config)), check=False) == config
    with pytest.raises(ConfigError, match="sensors.camera1.pixels must be a whole number, got 1.5"):
        load_config(_write(tmp_path, "[sensors]\ncamera1 = {pixels = 1.5}\n"), check=False)
    with pytest.raises(ConfigError, match="relearn.windo is not a known key"):
        load_config(_write(tmp_path, "[relearn]\nwindo = 3\n"), check=False)
