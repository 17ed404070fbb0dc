"""Every joint of a real URDF handled: mimic joints, joints off the chain, a zero-length last
segment, URDFs refused with one line, meshes found the way ROS users expect, and forward
kinematics linear in the number of joints."""

from __future__ import annotations

import re

import numpy as np
import pytest
import yourdfpy

from vmc import RobotModelError
from vmc.experiments.bench_joints import serial_chain_urdf
from vmc.world.cameras import BOOK_CAMERAS
from vmc.world.workspace import WorkSpace
from vmc.world.meshes import mesh_candidates, resolve_mesh, visual_model
from vmc.world.robot import ArmModel
from vmc.world.urdf import TOOL_LINK_SUFFIX
from vmc.world.world import World

LIMIT = '<limit lower="-2" upper="2" effort="1" velocity="1"/>'


def joint(name, parent, child, kind="revolute", axis="0 1 0", xyz="0 0 0.2", extra=LIMIT):
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}"/><axis xyz="{axis}"/>{extra}</joint>')


def urdf(*joints) -> str:
    """A robot of these joints: the link 'base' and every child link named in them."""
    links = ["base"] + re.findall(r'<child link="([^"]+)"', "".join(joints))
    return ('<?xml version="1.0"?><robot name="t">' + "".join(f'<link name="{n}"/>' for n in links)
            + "".join(joints) + "</robot>")


MIMIC = urdf(joint("j1", "base", "a", axis="0 0 1"),
             joint("j2", "a", "b", extra=LIMIT + '<mimic joint="j1" multiplier="-0.5" offset="0.2"/>'),
             joint("j3", "b", "c"),
             joint("fixed_tip", "c", "tool", kind="fixed", xyz="0.1 0 0.15", extra=""),
             joint("side_joint", "a", "side", extra='<limit lower="0.2" upper="0.6" effort="1" velocity="1"/>'))


def write(tmp_path, text, name="robot.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


def yourdfpy_tip(model: yourdfpy.URDF, arm: ArmModel, theta) -> np.ndarray:
    model.update_cfg(arm.urdf_configuration(theta))
    return model.get_transform(arm.ee_link, arm.root_link)[:3, 3]


def test_a_mimic_joint_follows_its_source_and_is_not_the_learners(tmp_path):
    arm = ArmModel.from_urdf(write(tmp_path, MIMIC), "tool")
    assert arm.joint_names == ("j1", "j3") and arm.n_joints == 2
    assert arm.chain_names == ("j1", "j2", "j3")
    np.testing.assert_allclose(arm.chain_angles([1.0, 0.3]), [1.0, -0.5 * 1.0 + 0.2, 0.3])
    oracle = yourdfpy.URDF.load(str(tmp_path / "robot.urdf"))
    for theta in np.random.default_rng(0).uniform(-2, 2, (20, 2)):
        np.testing.assert_allclose(arm.forward(theta), yourdfpy_tip(oracle, arm, theta), atol=1e-12)
    # the multilinear map (World.move's fast path) and the chain agree with mimic joints too
    theta = np.random.default_rng(1).uniform(-2, 2, (5, 2))
    np.testing.assert_allclose((arm.position_features(theta) @ arm.position_tensor)[:, :3], arm.forward(theta),
                               atol=1e-12)


def test_joints_off_the_chain_are_held_within_their_limits_and_pose_the_whole_urdf(tmp_path):
    arm = ArmModel.from_urdf(write(tmp_path, MIMIC), "tool")
    assert arm.neutral == {"side_joint": pytest.approx(0.4)}  # 0 is outside [0.2, 0.6]: the middle
    cfg = arm.urdf_configuration([0.5, -0.5])
    assert cfg == {"side_joint": pytest.approx(0.4), "j1": 0.5, "j3": -0.5}
    arm.urdf.update_cfg(cfg)  # every actuated joint given: yourdfpy accepts it


def test_the_panda_has_its_fingers_off_the_chain():
    from vmc.world.gallery import robot

    panda = robot("panda")
    arm = ArmModel.from_urdf(panda.path, panda.ee_link)
    assert arm.n_joints == 7 and set(arm.neutral) == {"panda_finger_joint1"}
    model = yourdfpy.URDF.load(str(panda.path), load_meshes=False)
    theta = np.linspace(-0.5, 0.5, 7)
    np.testing.assert_allclose(arm.forward(theta), yourdfpy_tip(model, arm, theta), atol=1e-12)


def _flange_arm(tmp_path):
    """A 3-joint arm whose end effector sits on its last joint, turned (a flange)."""
    text = urdf(joint("j1", "base", "a", axis="0 0 1", xyz="0 0 0.1"), joint("j2", "a", "b", xyz="0 0 0.3"),
                joint("j3", "b", "c", xyz="0 0 0.3"),
                '<joint name="flange" type="fixed"><parent link="c"/><child link="tool"/>'
                '<origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/></joint>')
    return ArmModel.from_urdf(write(tmp_path, text), "tool")


def test_extending_a_zero_length_last_segment_mounts_a_tool_along_the_flange_axis(tmp_path):
    arm = _flange_arm(tmp_path)
    assert arm.last_segment_length == 0
    longer = arm.lengthened(0.05)
    # the flange's z axis is the last joint frame's x axis (turned by 90° about y)
    np.testing.assert_allclose(longer.tip[:3, 3], [0.05, 0, 0], atol=1e-12)
    assert longer.last_segment_length == pytest.approx(0.05)
    theta = np.array([0.3, -0.4, 0.7])
    # the drawn tool ends where the model's end effector is
    model = yourdfpy.URDF.load(str(write(tmp_path, longer.urdf_string(), "longer.urdf")))
    model.update_cfg(longer.urdf_configuration(theta))
    tool = "tool" + TOOL_LINK_SUFFIX
    cylinder = model.link_map[tool].visuals[0]
    end = model.get_transform(tool, arm.root_link) @ cylinder.origin @ np.array([0, 0, cylinder.geometry.cylinder.length / 2, 1])
    np.testing.assert_allclose(end[:3], longer.forward(theta), atol=1e-12)
    assert not np.allclose(longer.forward(theta), arm.forward(theta))
    with pytest.raises(ValueError, match="non-positive"):
        arm.lengthened(-0.01)


BAD = [
    ("spherical joint", urdf(joint("ball", "base", "a", kind="spherical")), "a",
     r"joint 'ball' in .* has type 'spherical', which URDF does not have"),
    ("planar joint on the chain", urdf(joint("p", "base", "a", kind="planar", extra="")), "a",
     r"joint 'p' of type 'planar' on the chain to 'a' is not supported"),
    ("floating joint on the chain", urdf(joint("f", "base", "a", kind="floating", extra=""), joint("j", "a", "b")), "b",
     r"joint 'f' of type 'floating' on the chain to 'b' is not supported"),
    ("NaN in an origin", urdf(joint("j", "base", "a", xyz="0 nan 0.1")), "a",
     r"joint 'j' origin xyz in .* must be 3 finite numbers, got '0 nan 0.1'"),
    ("inf in an axis", urdf(joint("j", "base", "a", axis="0 inf 1")), "a",
     r"joint 'j' axis xyz in .* must be 3 finite numbers, got '0 inf 1'"),
    ("a word in an rpy", urdf('<joint name="j" type="revolute"><parent link="base"/><child link="a"/>'
                              '<origin rpy="0 zero 0"/>' + LIMIT + '</joint>'), "a",
     r"joint 'j' origin rpy in .* must be 3 finite numbers, got '0 zero 0'"),
    ("NaN in a visual origin", urdf(joint("j", "base", "a")).replace(
        '<link name="a"/>', '<link name="a"><visual><origin xyz="nan 0 0"/><geometry><box size="1 1 1"/></geometry></visual></link>'),
     "a", r"link 'a' visual origin xyz in .* must be 3 finite numbers"),
    ("limits without motion", urdf(joint("j", "base", "a", extra='<limit lower="0.5" upper="0.5" effort="1" velocity="1"/>')),
     "a", r"joint 'j' on the chain to 'a' has limits \[0.5, 0.5\], which leave no motion"),
    ("a mimic of nothing", urdf(joint("j", "base", "a", extra=LIMIT + '<mimic joint="ghost"/>')), "a",
     r"joint 'j' in .* mimics joint 'ghost', which is not declared"),
    ("only mimic joints", urdf(joint("j1", "base", "a", extra=LIMIT + '<mimic joint="j2"/>'),
                               joint("j2", "a", "b", extra=LIMIT + '<mimic joint="j1"/>')),
     "b", r"no joint that is not a mimic joint on the chain from 'base' to 'b'"),
    ("an SDF file", '<?xml version="1.0"?><sdf version="1.6"><model name="m"/></sdf>', "a",
     r"is not a URDF: its root element is <sdf>, not <robot> \(an SDF file"),
    ("another XML file", '<?xml version="1.0"?><html><body/></html>', "a",
     r"is not a URDF: its root element is <html>, not <robot>$"),
]


@pytest.mark.parametrize("what, text, ee, message", BAD, ids=[b[0] for b in BAD])
def test_bad_robots_get_one_line_naming_the_problem(tmp_path, recwarn, what, text, ee, message):
    with pytest.raises(RobotModelError, match=message) as info:
        ArmModel.from_urdf(write(tmp_path, text), ee)
    assert "\n" not in str(info.value)
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_mesh_paths_resolve_the_way_ros_users_expect(tmp_path, monkeypatch):
    # my_robot/urdf/arm.urdf names package://my_robot/meshes/a.stl, package://other/b.stl, c.stl, d.stl
    root = tmp_path / "ws" / "src" / "my_robot"
    (root / "urdf").mkdir(parents=True)
    (root / "meshes").mkdir()
    (root / "meshes" / "a.stl").write_text("x")
    (root / "urdf" / "c.stl").write_text("x")
    (tmp_path / "ws" / "src" / "other").mkdir()
    (tmp_path / "ws" / "src" / "other" / "b.stl").write_text("x")
    elsewhere = tmp_path / "elsewhere"
    (elsewhere / "third").mkdir(parents=True)
    (elsewhere / "third" / "e.stl").write_text("x")
    here = root / "urdf"
    assert resolve_mesh("package://my_robot/meshes/a.stl", here) == root / "meshes" / "a.stl"  # the package up the tree
    assert resolve_mesh("package://other/b.stl", here) == tmp_path / "ws" / "src" / "other" / "b.stl"  # beside it
    assert resolve_mesh("c.stl", here) == here / "c.stl"  # next to the URDF
    assert resolve_mesh(f"file://{here / 'c.stl'}", None) == here / "c.stl"
    assert resolve_mesh("package://third/e.stl", here) is None
    assert resolve_mesh("package://third/e.stl", here, [elsewhere]) == elsewhere / "third" / "e.stl"  # --package-path
    monkeypatch.setenv("VMC_PACKAGE_PATH", str(elsewhere))
    from vmc.world.meshes import search_path
    assert resolve_mesh("package://third/e.stl", here, search_path()) == elsewhere / "third" / "e.stl"
    assert mesh_candidates("d.stl", here, [elsewhere]) == [here / "d.stl", elsewhere / "d.stl"]


BOX_MESH = "solid box\n" + "".join(
    f"facet normal 0 0 1\nouter loop\nvertex {a}\nvertex {b}\nvertex {c}\nendloop\nendfacet\n"
    for a, b, c in [("0 0 0", "1 0 0", "0 1 0"), ("0 0 0", "0 1 0", "0 0 1"), ("0 0 0", "0 0 1", "1 0 0"),
                    ("1 0 0", "0 1 0", "0 0 1")]) + "endsolid box\n"


def _mesh_robot(tmp_path, mesh: str, collision: str = '<box size="0.1 0.1 0.1"/>') -> ArmModel:
    text = urdf(joint("j1", "base", "a", axis="0 0 1"), joint("j2", "a", "b")).replace(
        '<link name="a"/>', f'<link name="a"><visual><geometry><mesh filename="{mesh}"/></geometry></visual>'
                            f'<collision><geometry>{collision}</geometry></collision></link>')
    return ArmModel.from_urdf(write(tmp_path, text), "b")


def test_a_found_mesh_is_drawn_and_a_missing_one_falls_back_with_one_warning(tmp_path):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "a.stl").write_text(BOX_MESH)
    lines = []
    model = visual_model(_mesh_robot(tmp_path, "package://meshes/a.stl"), warn=lines.append)
    assert lines == [] and len(model.scene.geometry) == 1
    model = visual_model(_mesh_robot(tmp_path, "package://gone/a.stl"), warn=lines.append)
    assert len(lines) == 1 and "mesh package://gone/a.stl of link 'a' not found" in lines[0]
    assert "drawing its collision geometry instead" in lines[0]
    assert len(model.scene.geometry) == 1  # the collision box
    lines.clear()
    model = visual_model(_mesh_robot(tmp_path, "gone.stl", collision='<mesh filename="gone.stl"/>'), warn=lines.append)
    assert len(lines) == 1 and "drawing a small sphere instead" in lines[0] and len(model.scene.geometry) == 1


def test_a_mesh_file_that_is_not_a_mesh_is_an_error(tmp_path):
    (tmp_path / "broken.stl").write_text("this is not a mesh")
    arm = _mesh_robot(tmp_path, "broken.stl")
    with pytest.raises(RobotModelError, match=r"mesh file .*broken.stl is not a mesh") as info:
        visual_model(arm)
    assert "\n" not in str(info.value)
    arm.forward(np.zeros(2))  # learning never needed it


def test_world_move_is_the_same_by_either_map_and_long_chains_use_the_chain(tmp_path):
    for n in (5, 6, 12):
        arm = ArmModel.from_urdf(write(tmp_path, serial_chain_urdf(n), f"chain{n}.urdf"))
        world = World(arm, BOOK_CAMERAS, WorkSpace())
        assert world.fused == (n <= 5)
        theta = np.random.default_rng(n).uniform(-1, 1, (3, 1, n))
        np.testing.assert_allclose(world.move(theta), BOOK_CAMERAS.see(arm.forward(theta)), atol=1e-12)
