"""Bad input of every kind gets one clear line naming the problem; divergence is caught and said.

The cases here are the rows of docs/bad-input.md (with tests/test_config_file.py for TOML fields
and tests/test_persistence.py for map files).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from vmc import ArmModel, Config, ConfigError, DivergenceError, InitConfig, Learner, RobotModelError
from vmc.cli import main

# --- URDF files ---------------------------------------------------------------------------------

HEAD = '<?xml version="1.0"?>\n<robot name="bad">\n'
LINKS = '<link name="a"/><link name="b"/><link name="c"/>\n'


def _joint(name, parent, child, kind="revolute", axis="0 0 1", limit=True):
    lim = '<limit lower="-1" upper="1" effort="1" velocity="1"/>' if limit else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0 0 0.1"/><axis xyz="{axis}"/>{lim}</joint>\n')


BAD_URDFS = [
    ("not XML", "this is not a robot", "c", r"malformed URDF .*bad\.urdf"),
    ("unclosed tag", HEAD + LINKS + "<joint name='j'", "c", r"malformed URDF"),
    ("a kinematic loop", HEAD + LINKS + _joint("j1", "a", "b") + _joint("j2", "b", "c") + _joint("j3", "c", "b"),
     "c", r"not a tree: link 'b' has two parent joints \('j1', 'j3'\), a kinematic loop"),
    ("no such end-effector link", HEAD + LINKS + _joint("j1", "a", "b") + _joint("j2", "b", "c"), "hand",
     r"end-effector link 'hand' not in URDF 'bad' \(links: \['a', 'b', 'c'\]\)"),
    ("no movable joint", HEAD + LINKS + _joint("j1", "a", "b", "fixed") + _joint("j2", "b", "c", "fixed"), "c",
     r"no movable joint on the chain from 'a' to 'c'"),
    ("a floating joint", HEAD + LINKS + _joint("j1", "a", "b", "floating", limit=False) + _joint("j2", "b", "c"), "c",
     r"joint 'j1' of type 'floating' on the chain to 'c' is not supported"),
    ("a zero joint axis", HEAD + LINKS + _joint("j1", "a", "b", axis="0 0 0") + _joint("j2", "b", "c"), "c",
     r"joint 'j1' has a zero or invalid axis"),
]


@pytest.mark.parametrize("what, text, ee_link, message", BAD_URDFS, ids=[c[0] for c in BAD_URDFS])
def test_bad_urdfs_are_refused_with_the_problem_named(tmp_path, recwarn, what, text, ee_link, message):
    path = tmp_path / "bad.urdf"
    path.write_text(text + ("</robot>\n" if text.startswith(HEAD) and "<joint name='j'" not in text else ""))
    with pytest.raises(RobotModelError, match=message) as info:
        ArmModel.from_urdf(path, ee_link)
    assert "\n" not in str(info.value)
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]  # nothing from deep inside either


def test_a_missing_urdf_file_is_named(tmp_path):
    with pytest.raises(RobotModelError, match="URDF file not found: .*missing.urdf"):
        ArmModel.from_urdf(tmp_path / "missing.urdf")


# --- the command line ----------------------------------------------------------------------------


def _run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def _doc_row(start: str) -> tuple[list[str], str]:
    """The inputs (backticked, left cell) and the answer (right cell) of the row of
    docs/bad-input.md that starts with `start`."""
    doc = (Path(__file__).resolve().parents[1] / "docs" / "bad-input.md").read_text()
    row = next(line for line in doc.splitlines() if line.startswith(start))
    left, right = row.split(" | ", 1)
    return re.findall(r"`([^`]+)`", left), right


def test_the_doc_s_lattice_rows_are_what_the_code_does(tmp_path, capsys):
    """The doc once said `--lattice 1x12x4` and `shape = [7, 1, 4]` were refused (">= 2") while every
    part of vmc takes an axis of 1 (a lattice one node thick): the rows and the code now agree."""
    from vmc.cli import build_parser
    from vmc.io.config_file import load_config

    inputs, answer = _doc_row("| `--lattice 0x12x4`")
    message = re.search(r"`argument --lattice: ([^`]+)`", answer).group(1)
    for flag in inputs:
        value = flag.split()[1]
        code, _, err = _run(["curve", "--out", str(tmp_path / "o"), "--lattice", value], capsys)
        assert code == 2 and message.replace("'0x12x4'", repr(value)) in err, (flag, err)
    inputs, answer = _doc_row("| `--lattice 1x12x4`")
    assert answer.startswith("not refused")
    for flag in inputs:
        shape = build_parser().parse_args(["curve", "--out", "o", *flag.split()]).lattice
        assert Config(lattice_shape=shape).lattice_shape == shape
    inputs, answer = _doc_row("| `shape = [7, 0, 4]`")
    message = re.search(r"`(lattice\.shape[^`]+)`", answer).group(1)
    for text in inputs:
        toml = tmp_path / "l.toml"
        toml.write_text(f"[lattice]\nshape = {text.removeprefix('shape = ')}\n")
        with pytest.raises(ConfigError) as info:
            load_config(toml)
        assert message.replace("got 0", f"got {text.split(',')[1].strip()}") in str(info.value), info.value
    toml.write_text("[lattice]\nshape = [7, 1, 4]\n")
    assert "`[7, 1, 4]` is a lattice one node thick, accepted" in answer and load_config(toml).lattice_shape == (7, 1, 4)


BAD_FLAGS = [
    (["--lattice", "0x12x4"], "expected three sizes >= 1 like 7x12x4, got '0x12x4'"),
    (["--lattice", "7x-1x4"], "expected three sizes >= 1 like 7x12x4, got '7x-1x4'"),
    (["--lattice", "7x12"], "expected three sizes >= 1 like 7x12x4, got '7x12'"),
    (["--seeds", "0"], "must be >= 1, got 0"),
    (["--steps", "-5"], "must be >= 0, got -5"),
    (["--eps-initial", "nan"], "must be finite, got 'nan'"),
    (["--eps-initial", "1.5"], "eps must lie in [0, 1] (a step size), got 1.5 -> 0.005"),
    (["--sigma-out-initial", "1", "--sigma-out-final", "0"], "sigma_out: initial and final must both be > 0, or both 0"),
    (["--t-max", "0"], "eps t_max must be > 0, got 0.0"),
    (["--a-range", "-1"], "init a_range must be >= 0, got -1.0"),
    (["--theta-low", "0,0"], "--theta-low must have 3 values (one per joint), got 2"),
    (["--extension", "-0.5"], "--extension must be > -0.33 (the last segment is 0.33 long), got -0.5"),
    (["--max-theta-step", "-1"], "max_theta_step must be > 0, got -1.0"),
    (["--urdf", "nowhere.urdf"], "URDF file not found: nowhere.urdf"),
    (["--config", "nowhere.toml"], "config file not found: nowhere.toml"),
    (["--steps", "100", "--extend-at", "200"], "--extend-at 200 lies beyond --steps 100"),
    # floats at the edge: what the rule divides by, adds to lengths, or draws between
    (["--sigma-out-initial", "1e-200", "--sigma-out-final", "1e-200"],
     "sigma_out initial must be 0 or between 1e-150 and 1e+150 (the rule divides by it), got 1e-200"),
    (["--eps-initial", "1e-320"], "eps initial must be 0 or between 1e-150 and 1e+150 (the rule divides by it), got 1e-320"),
    (["--extension", "1e308"], "extension must lie in [-1000, 1000], got 1e+308"),
    (["--a-range", "1e308"], "init a_range must lie in [0, 1e+100], got 1e+308"),
    (["--theta-low=1,1,1", "--theta-high=1,1,1"], "init theta_high[0] must exceed theta_low[0] = 1.0, got 1.0"),
    (["--theta-low=-1e308,0,0"], "init theta_low must lie in [-1000, 1000], got -1e+308"),
]


@pytest.mark.parametrize("flags, message", [c for c in BAD_FLAGS if c[1] is not None])
def test_bad_flags_get_one_line_and_status_2(flags, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = _run(["curve", "--out", "out", "--quiet", "--no-plot"] + flags, capsys)
    assert code == 2
    assert err.startswith("vmc: error: ") and err.count("\n") == 1, err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_a_book_scene_the_arm_cannot_reach_points_to_auto_scene(capsys, tmp_path):
    from test_urdf_any import SLIDER_URDF

    urdf = tmp_path / "slider.urdf"
    urdf.write_text(SLIDER_URDF)
    code, _, err = _run(["curve", "--out", str(tmp_path / "o"), "--urdf", str(urdf), "--ee-link", "tool"], capsys)
    assert code == 2 and err.count("\n") == 1
    assert "the arm cannot reach" in err and "--auto-scene" in err


def test_save_final_and_reach_from_the_command_line(capsys, tmp_path):
    path = tmp_path / "m.npz"
    code, out, err = _run(["curve", "--out", str(tmp_path / "o"), "--steps", "200", "--seeds", "2", "--lattice",
                           "4x6x3", "--eval-every", "100", "--eval-targets", "50", "--no-plot", "--quiet",
                           "--save-final", str(path)], capsys)
    assert code == 0 and str(path) in out and path.is_file()
    code, out, err = _run(["reach", "--map", str(path), "0.3", "0.1", "0.1", "--network", "1"], capsys)
    assert code == 0, err
    lines = out.splitlines()
    assert "200 steps, seed 1" in lines[0] and "inside the work space" in lines[1]
    assert [line.split(":")[0].strip() for line in lines[2:]] == ["gross move", "correction 1", "correction 2"]
    errors = [float(line.rsplit("error", 1)[1]) for line in lines[2:]]
    from vmc.io.maps import load_learner

    expected = load_learner(path).reach([0.3, 0.1, 0.1], corrections=2, network=1)["errors"]
    np.testing.assert_allclose(errors, expected, atol=1e-6)


@pytest.mark.parametrize("argv, message", [
    (["reach", "--map", "MAP", "0.3", "0.1"], "the following arguments are required: X"),
    (["reach", "--map", "MAP", "0.3", "zero", "0.1"], "expected a number, got 'zero'"),
    (["reach", "--map", "MAP", "0.3", "nan", "0.1"], "must be finite, got 'nan'"),
    (["reach", "--map", "MAP", "0.3", "0.1", "0.1", "--network", "3"], "--network 3: the map has 1 network(s), 0..0"),
    (["reach", "--map", "MAP", "0.3", "2", "0.1"], "target [0.3, 2.0, 0.1] is not seen by both cameras"),
    (["reach", "--map", "NOPE", "0.3", "0.1", "0.1"], "map file not found"),
    (["reach", "--map", "CUT", "0.3", "0.1", "0.1"], "is truncated or corrupted"),
])
def test_bad_reach_input(argv, message, capsys, tmp_path):
    from vmc.io.maps import save_learner

    good = save_learner(Learner(Config(lattice_shape=(3, 4, 2))), tmp_path / "m.npz")
    (tmp_path / "cut.npz").write_bytes(good.read_bytes()[:300])
    paths = {"MAP": str(good), "NOPE": str(tmp_path / "nope.npz"), "CUT": str(tmp_path / "cut.npz")}
    code, _, err = _run([paths.get(a, a) for a in argv], capsys)
    assert code == 2 and err.startswith("vmc: error: ") and err.count("\n") == 1, err
    assert message in err


# --- divergence ---------------------------------------------------------------------------------

SMALL = Config(lattice_shape=(3, 4, 2), seeds=(0, 1))


def test_nan_in_the_state_is_divergence_at_once_and_freezes_that_network():
    learner = Learner(SMALL)
    learner.step(20)
    learner.A[1, :] = np.nan  # network 1 (seed 1) is damaged
    frozen = [a.copy() for a in (learner.w[1], learner.theta[1])]
    learner.step(10)
    assert learner.diverged_at.tolist() == [-1, 20]
    assert np.array_equal(learner.w[1], frozen[0]) and np.array_equal(learner.theta[1], frozen[1])
    assert np.all(np.isfinite(learner.w[0])) and learner.t == 30  # network 0 learns on
    with pytest.raises(DivergenceError, match=r"learning diverged \(seed 1 at step 20\)") as info:
        learner.check()
    assert info.value.seeds == [1] and info.value.steps == [20] and "\n" not in str(info.value)


def test_exploding_a_is_divergence_and_nothing_changes_in_that_step():
    learner = Learner(Config(lattice_shape=(3, 4, 2), init=InitConfig(kind="book", a_range=1e12)))
    before = [x.copy() for x in (learner.w, learner.theta, learner.A)]
    learner.step(5)
    assert learner.diverged_at.tolist() == [0]
    for a, b in zip(before, (learner.w, learner.theta, learner.A)):
        assert np.array_equal(a, b)


def test_the_command_line_says_which_seed_diverged_and_at_which_step(capsys, tmp_path):
    path = tmp_path / "good.npz"
    path.write_bytes(b"an old good map")
    code, out, err = _run(["curve", "--out", str(tmp_path / "o"), "--steps", "100", "--seeds", "1",
                           "--lattice", "3x4x2", "--init", "book", "--a-range", "1e12", "--eval-every", "50",
                           "--eval-targets", "20", "--no-plot", "--quiet", "--save-final", str(path)], capsys)
    assert code == 1
    assert "diverged (stopped learning): seed 0 at step 0" in out
    assert err == f"vmc: error: learning diverged (seed 0 at step 0); not saving {path}\n"
    assert path.read_bytes() == b"an old good map"  # nothing already saved is touched


def test_the_app_stops_says_so_and_reset_recovers():
    from app.session import Session

    session = Session("arm3", 0, eval_targets=20)
    try:
        with session._lock:
            session.learner.step(10)
            session.learner.A[0, :] = np.nan
        session.step(5)
        snap = session.snapshot()
        assert not snap.running
        assert "learning stopped: learning diverged (seed 0 at step 10)" in snap.message
        session.run()  # Run again: stops again at once, with the same message
        session.step(1)
        assert "at step 10" in session.snapshot().message and session.learner.t == 10 + 5 + 1 - 0
        session.reset()
        assert not session.learner.diverged.any() and session.learner.t == 0
        session.step(3)
        assert session.learner.t == 3
    finally:
        session.close()


def test_flags_given_override_the_config_file():
    from pathlib import Path

    from vmc.cli import build_parser, config_from_args

    example = str(Path(__file__).resolve().parents[1] / "examples" / "big_arm.toml")
    parser = build_parser()
    args = parser.parse_args(["curve", "--out", "x", "--config", example, "--lattice", "4x6x3", "--eps-initial", "0.8"])
    config = config_from_args(args, tuple(range(8)))
    assert config.lattice_shape == (4, 6, 3) and config.schedules.eps.initial == 0.8
    assert config.seeds == (0, 1, 2)  # the file's, as --seeds was not given
    assert config.workspace.high == (1.25, 0.875, 0.575) and config.extension == 0.125  # the file's
    args = parser.parse_args(["curve", "--out", "x", "--config", example, "--seeds", "2", "--t-max", "5000"])
    config = config_from_args(args, (0, 1))
    assert config.seeds == (0, 1) and config.schedules.sigma_out.t_max == 5000
