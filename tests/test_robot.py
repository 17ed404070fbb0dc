"""The arm model read from URDF: FK against yourdfpy, lengthening, and refused URDFs."""

import numpy as np
import pytest
import yourdfpy

from vmc.world.robot import ArmModel, RobotModelError, robot_path


def yourdfpy_positions(urdf, ee_link, thetas):
    out = []
    for q in thetas:
        urdf.update_cfg(q)
        out.append(urdf.get_transform(ee_link, urdf.base_link)[:3, 3])
    return np.array(out)


@pytest.mark.parametrize("name", ["arm3", "arm5"])
def test_forward_kinematics_matches_yourdfpy(name):
    arm = ArmModel.from_urdf(name)
    rng = np.random.default_rng(1)
    thetas = rng.uniform(-3, 3, (100, arm.n_joints))  # > 64: also the batched-BLAS path
    oracle = yourdfpy_positions(yourdfpy.URDF.load(str(robot_path(name))), "end_effector", thetas)
    np.testing.assert_allclose(arm.forward(thetas), oracle, atol=1e-9)


@pytest.mark.parametrize("name", ["arm3", "arm5"])
def test_lengthened_arm_matches_its_own_urdf(name):
    arm = ArmModel.from_urdf(name)
    longer = arm.lengthened(0.05)
    assert longer.last_segment_length == pytest.approx(arm.last_segment_length + 0.05)
    assert longer.extension == pytest.approx(0.05)
    rng = np.random.default_rng(2)
    thetas = rng.uniform(-3, 3, (30, arm.n_joints))
    # The rebuilt URDF (what the viewer shows), reparsed from its XML text, agrees with the model.
    reparsed = yourdfpy.URDF.load(_write(longer.urdf_string()))
    np.testing.assert_allclose(longer.forward(thetas), yourdfpy_positions(reparsed, "end_effector", thetas),
                               atol=1e-9)
    # The original is untouched: restoring is going back to it.
    np.testing.assert_allclose(arm.forward(thetas), yourdfpy_positions(arm.urdf, "end_effector", thetas),
                               atol=1e-9)
    assert not np.allclose(arm.forward(thetas), longer.forward(thetas))


def test_lengthening_grows_the_segment_cylinder():
    arm = ArmModel.from_urdf("arm3")
    longer = arm.lengthened(0.05)
    def seg(model):
        link = model.urdf.link_map["link3"]
        return next(v for v in link.visuals if v.geometry.cylinder is not None)
    assert seg(longer).geometry.cylinder.length == pytest.approx(seg(arm).geometry.cylinder.length + 0.05)
    assert seg(longer).origin[2, 3] == pytest.approx(seg(arm).origin[2, 3] + 0.025)


def test_batched_shapes_and_jacobian():
    arm = ArmModel.from_urdf("arm3")
    theta = np.zeros((2, 5, 3))
    assert arm.forward(theta).shape == (2, 5, 3)
    # Straight up at zero angles: base height + both segments.
    np.testing.assert_allclose(arm.forward(np.zeros(3)), [0, 0, 0.13 + 0.31 + 0.33], atol=1e-12)
    # Bending the elbow by 90 degrees puts the forearm along +x.
    np.testing.assert_allclose(arm.forward([0, 0, np.pi / 2]), [0.33, 0, 0.44], atol=1e-12)
    J = arm.jacobian(np.array([0.3, 0.4, 1.2]))
    assert J.shape == (3, 3)
    with pytest.raises(ValueError, match="last dimension 3"):
        arm.forward(np.zeros(4))


PRISMATIC_URDF = """<?xml version="1.0"?>
<robot name="slider">
  <link name="world"/>
  <link name="carriage"/>
  <link name="upper"/>
  <link name="fore"/>
  <link name="tool"/>
  <link name="side"/>
  <joint name="base_offset" type="fixed"><parent link="world"/><child link="carriage_mount"/>
    <origin xyz="0.1 -0.2 0.05" rpy="0 0 0.3"/></joint>
  <link name="carriage_mount"/>
  <joint name="rail" type="prismatic"><parent link="carriage_mount"/><child link="carriage"/>
    <axis xyz="0 1 0"/><limit lower="-0.3" upper="0.3" effort="1" velocity="1"/></joint>
  <joint name="turn" type="continuous"><parent link="carriage"/><child link="upper"/>
    <origin xyz="0 0 0.1" rpy="0.1 0 0"/><axis xyz="0 0 1"/></joint>
  <joint name="lift" type="revolute"><parent link="upper"/><child link="fore"/>
    <origin xyz="0.05 0 0.2"/><axis xyz="0 1 1"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="tip" type="fixed"><parent link="fore"/><child link="tool"/><origin xyz="0.25 0 0"/></joint>
  <joint name="off_chain" type="revolute"><parent link="upper"/><child link="side"/>
    <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
"""


def _write(text, tmp=[]):
    import tempfile
    f = tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False)
    text = text.decode() if isinstance(text, bytes) else text
    f.write(text)
    f.close()
    return f.name


def test_prismatic_chain_with_offset_base_and_off_chain_joint():
    path = _write(PRISMATIC_URDF)
    arm = ArmModel.from_urdf(path, ee_link="tool")
    assert arm.joint_names == ("rail", "turn", "lift")
    assert arm.prismatic.tolist() == [True, False, False]
    assert np.isinf(arm.lower[1]) and arm.lower[0] == -0.3
    urdf = yourdfpy.URDF.load(path)
    rng = np.random.default_rng(3)
    thetas = rng.uniform(-1, 1, (40, 3))
    cfgs = np.concatenate([thetas, np.zeros((40, 1))], axis=1)  # off-chain joint held at zero
    names = urdf.actuated_joint_names
    order = [names.index(n) for n in ("rail", "turn", "lift", "off_chain")]
    full = np.zeros_like(cfgs)
    full[:, order] = cfgs
    np.testing.assert_allclose(arm.forward(thetas), yourdfpy_positions(urdf, "tool", full), atol=1e-9)


@pytest.mark.parametrize("text, ee, message", [
    ("<robot name='x'><link name='a'/>", "a", "malformed URDF"),
    ("<robot name='x'><link name='a'/><link name='b'/><joint name='j' type='fixed'>"
     "<parent link='a'/><child link='b'/></joint></robot>", "b", "no movable joint"),
    ("<robot name='x'><link name='a'/><link name='b'/><joint name='j' type='revolute'>"
     "<parent link='a'/><child link='b'/><axis xyz='0 0 1'/><limit lower='-1' upper='1' effort='1' velocity='1'/>"
     "</joint></robot>", "hand", "end-effector link 'hand' not in URDF"),
    ("<robot name='x'><link name='a'/><link name='b'/><link name='c'/>"
     "<joint name='j1' type='revolute'><parent link='a'/><child link='b'/><axis xyz='0 0 1'/>"
     "<limit lower='-1' upper='1' effort='1' velocity='1'/></joint>"
     "<joint name='j2' type='revolute'><parent link='c'/><child link='b'/><axis xyz='0 0 1'/>"
     "<limit lower='-1' upper='1' effort='1' velocity='1'/></joint></robot>", "b", "two parent joints"),
])
def test_bad_urdf_is_refused_with_a_clear_message(text, ee, message):
    with pytest.raises(RobotModelError, match=message) as info:
        ArmModel.from_urdf(_write(text), ee_link=ee)
    assert "\n" not in str(info.value)


def test_missing_file_and_unknown_name():
    with pytest.raises(RobotModelError, match="URDF file not found"):
        ArmModel.from_urdf("/nonexistent/robot.urdf")
    with pytest.raises(RobotModelError, match="unknown arm 'arm9'.*arm3"):
        ArmModel.from_urdf("arm9")


def test_impossible_lengthening():
    arm = ArmModel.from_urdf("arm3")
    with pytest.raises(ValueError, match="non-positive"):
        arm.lengthened(-1.0)
    with pytest.raises(ValueError, match="finite"):
        arm.lengthened(float("nan"))


@pytest.mark.parametrize("source", ["arm3", "arm5", "prismatic"])
def test_multilinear_form_equals_the_chain(source):
    """World.move's fast path: position_features(θ) @ position_tensor is forward kinematics."""
    arm = ArmModel.from_urdf(_write(PRISMATIC_URDF), ee_link="tool") if source == "prismatic" else ArmModel.from_urdf(source)
    theta = np.random.default_rng(4).uniform(-1, 1, (2, 7, arm.n_joints))
    p = arm.position_features(theta) @ arm.position_tensor
    np.testing.assert_allclose(p[..., :3], arm.forward(theta), atol=1e-12)
    np.testing.assert_allclose(p[..., 3], 1.0, atol=1e-12)
