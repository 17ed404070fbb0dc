"""The gallery of well-known arms: `vmc robots`, `--robot NAME`, without the extra, and the auto
scene each gets (which the learner's init must then accept)."""

from __future__ import annotations

import numpy as np
import pytest

from vmc import RobotModelError
from vmc.cli import main
from vmc.world.gallery import GALLERY, INSTALL_HINT, available, robot
from vmc.world.scene import INIT_MARGIN, INIT_POSES, auto_scene, init_fraction
from vmc.world.robot import ArmModel

pytestmark = pytest.mark.skipif(not available(), reason="example-robot-data (the robots extra) is not installed")


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_vmc_robots_lists_every_arm_with_its_joints_and_link(capsys):
    code, out, _ = run(["robots"], capsys)
    assert code == 0
    for name, joints, link in (("ur5", 6, "tool0"), ("panda", 7, "panda_hand_tcp"), ("xarm7", 7, "link_eef"),
                               ("tiago_arm", 8, "arm_tool_link")):
        assert any(line.split()[:3] == [name, str(joints), link] for line in out.splitlines()), name
    assert len(available()) == len(GALLERY)


def test_without_the_extra_the_list_says_how_to_get_it(capsys, monkeypatch, tmp_path):
    monkeypatch.setenv("VMC_ROBOT_DATA", str(tmp_path / "nowhere"))
    code, out, _ = run(["robots"], capsys)
    assert code == 0 and INSTALL_HINT in out and "not installed" in out
    code, _, err = run(["curve", "--robot", "ur5", "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and err.count("\n") == 1 and "example-robot-data, which is not installed: pip install" in err


def test_an_unknown_robot_and_two_arms_at_once_are_one_line(capsys, tmp_path):
    code, _, err = run(["curve", "--robot", "ur6", "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "unknown robot 'ur6': the gallery has ur3, ur5" in err and err.count("\n") == 1
    code, _, err = run(["curve", "--robot", "ur5", "--arm", "arm5", "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "name two arms" in err
    with pytest.raises(RobotModelError, match="unknown robot"):
        robot("nosuch")


def test_a_flange_arm_learns_and_extends_its_tool_from_the_command_line(capsys, tmp_path):
    """xArm7's end effector lies on its last joint: --extend-at lengthens the tool, the CSV is written."""
    code, out, err = run(["curve", "--robot", "xarm7", "--steps", "40", "--extend-at", "20", "--seeds", "1",
                          "--eval-every", "20", "--eval-targets", "50", "--out", str(tmp_path / "x")], capsys)
    assert code == 0, err
    rows = (tmp_path / "x" / "curve.csv").read_text().splitlines()
    assert sum(",True," in r or ",1," in r for r in rows[1:]) >= 1  # rows after the extension


def test_the_so100_extends_by_a_share_of_its_reach(tmp_path):
    """`vmc curve --robot so100 --extend-at` lengthens the SO-100 by the book's share of its reach,
    not by the book arm's 0.05 (a fifth of its box)."""
    from vmc.cli import build_parser, config_from_args
    from vmc.world.scene import auto_extension, horizontal_reach

    args = build_parser().parse_args(["curve", "--robot", "so100", "--extend-at", "20", "--out", str(tmp_path)])
    config = config_from_args(args, (0,))
    arm = ArmModel.from_urdf(config.arm, config.ee_link)
    assert config.extension == auto_extension(arm) < 0.05
    assert config.extension / horizontal_reach(arm) == pytest.approx(0.05 / 0.64, rel=2e-3)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["talos_left_arm", "tiago_arm", "so100"])
def test_humanoid_and_small_arms_get_an_auto_scene_their_init_accepts(name):
    """The Talos arm's first auto box (0.22 long, beside the body) left init 4 of 20 000 poses; now
    a box is proposed only where init finds its nodes (the others: vmc robots --measure, browser tests)."""
    entry = robot(name)
    arm = ArmModel.from_urdf(entry.path, entry.ee_link)
    box, cameras = auto_scene(arm)
    assert init_fraction(arm, box) >= INIT_MARGIN * 336 / INIT_POSES
    assert np.all(np.isfinite(cameras.see(box.corners())))


def test_app_start_up_errors_are_the_clis_one_liners(capsys, tmp_path):
    from app.__main__ import main as app_main
    from vmc.experiments.bench_joints import serial_chain_urdf

    with pytest.raises(SystemExit) as info:
        app_main(["--robot", "ur6"])
    assert info.value.code == 2 and "unknown robot 'ur6'" in capsys.readouterr().err
    (tmp_path / "broken.stl").write_text("this is not a mesh")
    urdf = tmp_path / "chain.urdf"
    urdf.write_text(serial_chain_urdf(3).replace(
        '<link name="l1"/>', '<link name="l1"><visual><geometry><mesh filename="broken.stl"/></geometry></visual></link>'))
    with pytest.raises(SystemExit) as info:
        app_main(["--urdf", str(urdf), "--auto-scene"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.count("\n") == 1
    assert err.startswith("python -m app: error: mesh file ") and "broken.stl is not a mesh" in err
