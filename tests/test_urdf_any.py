"""Any serial-chain URDF: a robot the test writes itself (offset, turned base; a prismatic joint;
fixed joints; a mesh that is not there) learns to reach in its own automatic work space."""

from __future__ import annotations

import numpy as np
import pytest

from vmc import ArmModel, Config, ConfigError, Learner, Schedules, WorkSpace, positioning_error
from vmc.world.scene import auto_scene, check_scene, unreachable

SLIDER_URDF = """<?xml version="1.0"?>
<robot name="slider">
  <link name="world"/>
  <joint name="mount" type="fixed">
    <parent link="world"/><child link="pedestal"/>
    <origin xyz="0.05 -0.04 0.03" rpy="0 0 0.2"/>
  </joint>
  <link name="pedestal">
    <visual><geometry><mesh filename="package://slider/meshes/pedestal.stl"/></geometry></visual>
  </link>
  <joint name="turn" type="revolute">
    <parent link="pedestal"/><child link="column"/>
    <origin xyz="0 0 0.01" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1416" upper="3.1416" effort="1" velocity="1"/>
  </joint>
  <link name="column"/>
  <joint name="shoulder" type="revolute">
    <parent link="column"/><child link="boom"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0.2" upper="2.6" effort="1" velocity="1"/>
  </joint>
  <link name="boom"><visual><geometry><mesh filename="meshes/boom.dae"/></geometry></visual></link>
  <joint name="slide" type="prismatic">
    <parent link="boom"/><child link="ram"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.25" effort="1" velocity="1"/>
  </joint>
  <link name="ram"/>
  <joint name="tool_mount" type="fixed">
    <parent link="ram"/><child link="tool"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
  <joint name="camera_mount" type="fixed">
    <parent link="pedestal"/><child link="side_camera"/>
    <origin xyz="0.1 0 0.3" rpy="0 0 0"/>
  </joint>
  <link name="side_camera"/>
</robot>
"""


@pytest.fixture(scope="module")
def slider(tmp_path_factory):
    path = tmp_path_factory.mktemp("robot") / "slider.urdf"
    path.write_text(SLIDER_URDF)
    return path


@pytest.fixture(scope="module")
def scene(slider):
    return auto_scene(ArmModel.from_urdf(slider, "tool"))


def test_the_chain_is_read_with_its_prismatic_joint_and_offset_base(slider):
    arm = ArmModel.from_urdf(slider, "tool")  # the meshes referenced do not exist: still loads
    assert arm.joint_names == ("turn", "shoulder", "slide")
    assert arm.prismatic.tolist() == [False, False, True]
    # Straight up, slide out 0.1: base (0.05, -0.04, 0.03) + 0.01 + 0.12 + 0.15 + 0.1 + 0.1 up.
    np.testing.assert_allclose(arm.forward(np.array([0.0, 0.0, 0.1])), [0.05, -0.04, 0.51], atol=1e-12)
    # Leaning over by π/2 about the (turned) shoulder axis: out along the mount's x, turned by 0.2.
    p = arm.forward(np.array([0.0, np.pi / 2, 0.0]))
    np.testing.assert_allclose(p, [0.05 + 0.25 * np.cos(0.2), -0.04 + 0.25 * np.sin(0.2), 0.16], atol=1e-12)


def test_the_book_scene_is_refused_for_this_arm_with_a_reason(slider):
    arm = ArmModel.from_urdf(slider, "tool")
    with pytest.raises(ConfigError, match=r"cannot reach \d+ % of the work space"):
        check_scene(arm, WorkSpace(), Config().cameras)


def test_auto_scene_fits_the_arm(slider, scene):
    arm = ArmModel.from_urdf(slider, "tool")
    box, cameras = scene
    assert unreachable(arm, box)[0] == 0.0
    check_scene(arm, box, cameras)  # reachable, seen by both cameras, in depth
    # The book's shape (x : y : z = 0.4 : 0.7 : 0.23), in front of the base, scaled to the arm.
    np.testing.assert_allclose(box.size / box.size[1], np.array([0.4, 0.7, 0.23]) / 0.7, rtol=1e-9)
    assert box.low[0] > 0.05 and 0.2 < box.length < 0.7


def test_the_extension_scales_with_the_reach_in_an_automatic_scene(slider, tmp_path):
    """The book's 0.05 for the book's arm; for another arm the same share of its reach (0.05 / 0.64),
    unless given (a flag, a TOML key)."""
    from vmc.cli import build_parser, config_from_args
    from vmc.io.config_file import load_config, with_auto_scene
    from vmc.world.scene import auto_extension, horizontal_reach

    assert auto_extension(ArmModel.from_urdf("arm3")) == 0.05
    arm = ArmModel.from_urdf(slider, "tool")
    share = auto_extension(arm) / horizontal_reach(arm)
    assert share == pytest.approx(0.05 / 0.64, rel=2e-3) and auto_extension(arm) != 0.05
    config = with_auto_scene(Config(arm=str(slider), ee_link="tool"))
    assert config.extension == auto_extension(arm)
    assert with_auto_scene(Config(arm=str(slider), ee_link="tool", extension=0.02), keep_extension=True).extension == 0.02
    parse = lambda *flags: config_from_args(build_parser().parse_args(  # noqa: E731
        ["curve", "--out", str(tmp_path), "--urdf", str(slider), "--ee-link", "tool", "--auto-scene", *flags]), (0,))
    assert parse().extension == auto_extension(arm) and parse("--extension", "0.03").extension == 0.03
    toml = tmp_path / "slider.toml"
    toml.write_text(f'[arm]\nurdf = "{slider}"\nee_link = "tool"\n[scene]\nauto = true\n')
    assert load_config(toml).extension == auto_extension(arm)
    toml.write_text(f'[arm]\nurdf = "{slider}"\nee_link = "tool"\nextension = 0.04\n[scene]\nauto = true\n')
    assert load_config(toml).extension == 0.04


def test_auto_scene_of_the_book_arm_is_the_book_scene():
    box, cameras = auto_scene(ArmModel.from_urdf("arm3"))
    np.testing.assert_allclose(box.low, WorkSpace().low, atol=2e-3)
    np.testing.assert_allclose(box.high, WorkSpace().high, atol=2e-3)
    for cam, book in zip(cameras.cameras, Config().cameras.cameras):
        np.testing.assert_allclose(cam.position, book.position, atol=5e-3)
        np.testing.assert_allclose(cam.look_at, book.look_at, atol=5e-3)
        assert cam.focal_length == book.focal_length


def test_the_slider_learns_to_reach_in_its_own_work_space(slider, scene):
    box, cameras = scene
    steps = 2000
    config = Config(arm=str(slider), ee_link="tool", workspace=box, cameras=cameras, seeds=(0,),
                    schedules=Schedules().with_t_max(steps))
    learner = Learner(config)
    before = positioning_error(learner, 500, corrections=1)[0]
    learner.step(steps)
    after = positioning_error(learner, 500, corrections=1)[0]
    assert not learner.diverged.any()
    # Measured (3 seeds, 3000 steps): gross 0.6-0.7 %, one correction 0.08-0.09 % of the box.
    # At 2000 steps: about 1 % and 0.15 %; margins of 2-3x.
    assert after[0] < 0.03 * box.length
    assert after[1] < 0.005 * box.length
    assert after[1] < before[1] / 20
    # Lengthening the prismatic segment (the last one) and reaching still works.
    learner.extend_last_segment()
    assert learner.world.arm.last_segment_length == pytest.approx(0.15, abs=1e-12)
