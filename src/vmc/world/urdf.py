"""URDF files for the arm model: found, checked, read into a chain, and rewritten when lengthened.

`load_urdf` parses the file strictly and checks its link and joint graph before yourdfpy reads it,
so a truncated file, a loop, a missing link or a NaN is refused with one line naming it.
`read_chain` walks the chain root -> end-effector link into the arrays of `vmc.world.robot.ArmModel`
(mimic joints coupled to their sources, joints off the chain held at neutral values);
`_lengthened_urdf` and `_with_tool` rewrite the URDF so the viewer shows a lengthened last segment.
"""

from __future__ import annotations

import copy
import dataclasses
import os
from pathlib import Path

import numpy as np

from ..core.checks import first_line as _first_line

ROBOTS_DIR = Path(os.environ.get("VMC_ROBOTS_DIR", Path(__file__).resolve().parents[3] / "robots"))
DEFAULT_EE_LINK = "end_effector"

_MOVABLE = ("revolute", "continuous", "prismatic")


class RobotModelError(ValueError):
    """A URDF that cannot be turned into an arm model; the message names the problem."""


def robot_path(arm: str | os.PathLike) -> Path:
    """Resolve an arm given as a name in `robots/` ("arm3") or as a path to a URDF file."""
    text = str(arm)
    candidate = Path(text).expanduser()
    if candidate.suffix.lower() == ".urdf" or os.sep in text or candidate.exists():
        if not candidate.is_file():
            raise RobotModelError(f"URDF file not found: {candidate}")
        return candidate
    named = ROBOTS_DIR / f"{text}.urdf"
    if not named.is_file():
        known = sorted(p.stem for p in ROBOTS_DIR.glob("*.urdf"))
        raise RobotModelError(f"unknown arm {text!r}: not a file and not one of {known} in {ROBOTS_DIR}")
    return named


def load_urdf(arm: str | os.PathLike):
    """Load a URDF with yourdfpy (meshes resolved next to the file when they exist).

    The XML is parsed strictly first and the link/joint graph checked, so a truncated file, a
    loop or a missing link is refused with one line that names it, not deep inside yourdfpy.
    """
    import yourdfpy
    from lxml import etree

    path = robot_path(arm)
    try:
        tree = etree.parse(str(path), parser=etree.XMLParser(recover=False, remove_comments=True))
    except etree.XMLSyntaxError as exc:
        raise RobotModelError(f"malformed URDF {path}: {exc}") from None
    except OSError as exc:
        raise RobotModelError(f"cannot read URDF {path}: {exc}") from None
    _check_xml(tree.getroot(), path)
    try:
        urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False,
                                  mesh_dir=str(path.parent))
    except Exception as exc:  # yourdfpy raises lxml, KeyError, ValueError... name the file instead.
        raise RobotModelError(f"malformed URDF {path}: {_first_line(exc)}") from None
    _check_graph(urdf.robot, path)
    try:
        return yourdfpy.URDF(robot=urdf.robot, build_scene_graph=True, load_meshes=False,
                             mesh_dir=str(path.parent))
    except Exception as exc:
        raise RobotModelError(f"malformed URDF {path}: {_first_line(exc)}") from None


_URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
# Where a URDF holds numbers that forward kinematics (or the drawing) uses: element, attribute, count.
_NUMBERS = (("origin", "xyz", 3), ("origin", "rpy", 3), ("axis", "xyz", 3))


def _check_xml(root, path) -> None:
    """Refuse, before yourdfpy sees it, what it would misread: another format, a joint type URDF
    does not have, NaN/inf or garbage where a number belongs (yourdfpy turns those into NaN
    transforms, and trimesh warns on them, long before anything names the joint)."""
    tag = root.tag if isinstance(root.tag, str) else "?"
    if tag != "robot":
        hint = " (an SDF file: vmc reads URDF only; convert it, e.g. with sdformat_urdf or gz)" if tag == "sdf" else ""
        raise RobotModelError(f"{path} is not a URDF: its root element is <{tag}>, not <robot>{hint}")
    declared = {j.get("name") for j in root.findall("joint")}
    for joint in root.findall("joint"):  # direct children: <transmission> has <joint> elements too
        name, kind = joint.get("name"), joint.get("type")
        if kind not in _URDF_JOINT_TYPES:
            raise RobotModelError(f"joint {name!r} in {path} has type {kind!r}, which URDF does not have "
                                  f"({', '.join(_URDF_JOINT_TYPES)})")
        _check_numbers(joint, f"joint {name!r}", path)
        for limit in joint.findall("limit"):
            for key in ("lower", "upper"):
                if limit.get(key) is not None:
                    _numbers(limit.get(key), 1, f"joint {name!r} limit {key}", path)
        for mimic in joint.findall("mimic"):
            if mimic.get("joint") not in declared:
                raise RobotModelError(f"joint {name!r} in {path} mimics joint {mimic.get('joint')!r}, which is not declared")
            for key in ("multiplier", "offset"):
                if mimic.get(key) is not None:
                    _numbers(mimic.get(key), 1, f"joint {name!r} mimic {key}", path)
    for link in root.findall("link"):
        for part in (*link.findall("visual"), *link.findall("collision")):
            _check_numbers(part, f"link {link.get('name')!r} {part.tag}", path)


def _check_numbers(element, what: str, path) -> None:
    for child, attribute, count in _NUMBERS:
        for node in element.findall(child):
            if node.get(attribute) is not None:
                _numbers(node.get(attribute), count, f"{what} {child} {attribute}", path, GEOMETRY_LIMIT)


GEOMETRY_LIMIT = 1e6  # |x| of an origin, axis or size: a robot is metres; 1e308 overflowed the forward kinematics


def _numbers(text: str, count: int, what: str, path, limit: float = np.inf) -> np.ndarray:
    try:
        values = np.array([float(v) for v in text.split()])
    except ValueError:
        values = np.array([])
    if len(values) != count or not np.all(np.isfinite(values)):
        raise RobotModelError(f"{what} in {path} must be {count} finite number{'s' if count > 1 else ''}, got {text!r}")
    if np.any(np.abs(values) > limit):
        raise RobotModelError(f"{what} in {path} must lie within ±{limit:g}, got {text!r}")
    return values


def _unit_axis(joint) -> np.ndarray:
    """A movable joint's axis as a unit vector (URDF's default: x); RobotModelError if it has none."""
    axis = np.array([1.0, 0.0, 0.0]) if joint.axis is None else np.asarray(joint.axis, float)
    norm = np.linalg.norm(axis)
    if not np.isfinite(norm) or norm == 0:
        raise RobotModelError(f"joint {joint.name!r} has a zero or invalid axis {axis.tolist()}")
    return axis / norm


def _check_graph(robot, path) -> None:
    """Refuse URDFs whose joints do not form a tree over the declared links."""
    if robot is None:
        raise RobotModelError(f"malformed URDF {path}: no <robot> element")
    links = {link.name for link in robot.links}
    if not links:
        raise RobotModelError(f"malformed URDF {path}: no links")
    parent_of = {}
    for joint in robot.joints:
        for role, name in (("parent", joint.parent), ("child", joint.child)):
            if name not in links:
                raise RobotModelError(f"joint {joint.name!r} in {path} names {role} link {name!r}, which is not declared")
        if joint.child in parent_of:
            raise RobotModelError(
                f"URDF {path} is not a tree: link {joint.child!r} has two parent joints "
                f"({parent_of[joint.child]!r}, {joint.name!r}), a kinematic loop")
        parent_of[joint.child] = joint.name
        if joint.type != "fixed":
            _unit_axis(joint)  # before yourdfpy normalises it (0/0)
    roots = links - set(parent_of)
    if len(roots) != 1:
        raise RobotModelError(f"URDF {path} must have exactly one root link, found {sorted(roots) or 'none (a loop)'}")


def read_chain(urdf, ee_link: str) -> dict:
    """The chain root -> `ee_link` of a loaded yourdfpy.URDF as the arrays of an `ArmModel`
    (its fields but `urdf` and `extension`); RobotModelError names what does not fit."""
    robot = urdf.robot
    links = {link.name for link in robot.links}
    if ee_link not in links:
        raise RobotModelError(
            f"end-effector link {ee_link!r} not in URDF {robot.name!r} (links: {sorted(links)})"
        )
    parent_joint = {}
    for joint in robot.joints:
        if joint.child in parent_joint:
            raise RobotModelError(
                f"URDF {robot.name!r} is not a tree: link {joint.child!r} has two parent joints "
                f"({parent_joint[joint.child].name!r}, {joint.name!r}), a kinematic loop"
            )
        parent_joint[joint.child] = joint
    chain = []
    link, seen = ee_link, {ee_link}
    while link in parent_joint:
        joint = parent_joint[link]
        chain.append(joint)
        link = joint.parent
        if link in seen:
            raise RobotModelError(f"URDF {robot.name!r} has a kinematic loop through link {link!r}")
        seen.add(link)
    chain.reverse()
    root = link
    unsupported = [j for j in chain if j.type not in _MOVABLE + ("fixed",)]
    if unsupported:
        j = unsupported[0]
        raise RobotModelError(
            f"joint {j.name!r} of type {j.type!r} on the chain to {ee_link!r} is not supported "
            f"(revolute, continuous, prismatic, fixed)"
        )
    movable = [j for j in chain if j.type in _MOVABLE]
    independent = [j for j in movable if j.mimic is None]
    if not independent:
        what = "movable joint" if not movable else "joint that is not a mimic joint"
        raise RobotModelError(f"no {what} on the chain from {root!r} to {ee_link!r}")
    lower, upper = zip(*(_limits(j, ee_link) for j in independent))
    neutral = _neutral_values(robot, {j.name for j in independent})
    coupling, offset = _coupling(movable, independent, {j.name: j for j in robot.joints}, neutral)

    origins, axes = [], []
    pending = np.eye(4)
    for joint in chain:
        origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
        pending = pending @ origin
        if joint.type == "fixed":
            continue
        origins.append(pending)
        axes.append(_unit_axis(joint))
        pending = np.eye(4)
    return dict(
        name=robot.name,
        joint_names=tuple(j.name for j in independent),
        origins=np.array(origins),
        axes=np.array(axes),
        prismatic=np.array([j.type == "prismatic" for j in independent], dtype=bool),
        tip=pending,
        lower=np.array(lower),
        upper=np.array(upper),
        ee_link=ee_link,
        root_link=root,
        chain_names=tuple(j.name for j in movable),
        chain_prismatic=np.array([j.type == "prismatic" for j in movable], dtype=bool),
        coupling=coupling,
        coupling_offset=offset,
        neutral=neutral,
    )


_ZERO_LENGTH = 1e-9
TOOL_LINK_SUFFIX = "_vmc_tool"


def _limits(joint, ee_link: str) -> tuple[float, float]:
    """(lower, upper) of an independent chain joint; ±inf where unbounded. Refuses limits without motion."""
    lim = joint.limit
    if joint.type == "continuous" or lim is None or lim.lower is None or lim.upper is None:
        return -np.inf, np.inf
    lower, upper = float(lim.lower), float(lim.upper)
    if not upper > lower:
        raise RobotModelError(
            f"joint {joint.name!r} on the chain to {ee_link!r} has limits [{lower:g}, {upper:g}], which leave "
            f"no motion (make it a fixed joint, or give it a range)")
    return lower, upper


def _neutral(joint) -> float:
    """0 where the limits allow it, else the middle of the range."""
    lim = joint.limit
    if joint.type == "continuous" or lim is None or lim.lower is None or lim.upper is None:
        return 0.0
    lower, upper = float(lim.lower), float(lim.upper)
    return 0.0 if lower <= 0.0 <= upper else 0.5 * (lower + upper)


def _neutral_values(robot, independent: set[str]) -> dict[str, float]:
    """The held value of every actuated one-axis joint off the learner's chain."""
    return {j.name: _neutral(j) for j in robot.joints
            if j.type in _MOVABLE and j.mimic is None and j.name not in independent}


def _coupling(movable, independent, joints: dict, neutral: dict) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(M, L) multipliers and (M,) offsets giving the chain's angles from θ; (None, None) if q = θ."""
    if len(movable) == len(independent):
        return None, None
    column = {j.name: i for i, j in enumerate(independent)}
    coupling, offset = np.zeros((len(movable), len(independent))), np.zeros(len(movable))
    for row, joint in enumerate(movable):
        factor, shift, seen = 1.0, 0.0, set()
        while joint.mimic is not None:  # a mimic of a mimic follows the first source
            if joint.name in seen:
                raise RobotModelError(f"mimic joints {sorted(seen)} mimic each other in a loop")
            seen.add(joint.name)
            m = joint.mimic
            multiplier = 1.0 if m.multiplier is None else float(m.multiplier)
            # q = factor · (multiplier · source + offset) + shift
            shift += factor * (0.0 if m.offset is None else float(m.offset))
            factor *= multiplier
            joint = joints[m.joint]
        if joint.name in column:
            coupling[row, column[joint.name]] = factor
            offset[row] = shift
        else:  # the source is off the chain: held at its neutral value
            offset[row] = factor * neutral.get(joint.name, 0.0) + shift
    return coupling, offset


def _lengthened_urdf(urdf, last_joint: str, ee_link: str, direction_local: np.ndarray, d: float):
    """Copy of `urdf` with the segment from `last_joint` to `ee_link` longer by `d`."""
    import yourdfpy

    robot = copy.deepcopy(urdf.robot)
    joints = {j.name: j for j in robot.joints}
    by_child = {j.child: j for j in robot.joints}
    # Fixed joints between the last movable joint and the end effector, tip first.
    path, link = [], ee_link
    while link in by_child and by_child[link].name != last_joint:
        path.append(by_child[link])
        link = by_child[link].parent
    segment_link = joints[last_joint].child
    if path:
        # Stretch the fixed joint nearest the tip by d along the segment direction, expressed in
        # that joint's parent frame (the frames in between are fixed, so the direction is too).
        joint = path[0]
        to_parent = np.eye(4)
        for j in reversed(path[1:]):
            to_parent = to_parent @ (np.eye(4) if j.origin is None else j.origin)
        dir_parent = np.linalg.inv(to_parent[:3, :3]) @ direction_local
        origin = np.eye(4) if joint.origin is None else np.array(joint.origin, dtype=float)
        origin[:3, 3] += d * dir_parent
        joint.origin = origin
    # Grow cylinders of the segment's link that lie along the segment.
    for link_obj in robot.links:
        if link_obj.name != segment_link:
            continue
        for visual in link_obj.visuals:
            cyl = visual.geometry.cylinder if visual.geometry is not None else None
            if cyl is None:
                continue
            origin = np.eye(4) if visual.origin is None else np.array(visual.origin, dtype=float)
            if abs(abs(origin[:3, 2] @ direction_local) - 1.0) > 1e-6:
                continue  # not along the segment
            cyl.length = float(cyl.length) + d
            origin[:3, 3] += 0.5 * d * direction_local
            visual.origin = origin
    return yourdfpy.URDF(robot=robot, build_scene_graph=True, load_meshes=False)


def _with_tool(urdf, ee_link: str, direction_ee: np.ndarray, d: float):
    """Copy of `urdf` with a tool of length `d` on `ee_link`: a cylinder along `direction_ee`
    (a unit vector in the end-effector frame) from the link's origin, on a link of its own."""
    import yourdfpy

    robot = copy.deepcopy(urdf.robot)
    name = ee_link + TOOL_LINK_SUFFIX
    robot.links = [link for link in robot.links if link.name != name]
    robot.joints = [joint for joint in robot.joints if joint.child != name]
    z = direction_ee / np.linalg.norm(direction_ee)
    x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    origin = np.eye(4)
    origin[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    origin[:3, 3] = 0.5 * d * z
    grey = yourdfpy.Material(name="vmc_tool", color=yourdfpy.Color(rgba=np.array([0.35, 0.35, 0.35, 1.0])))
    # The visual's name must differ from the link's: viser names scene nodes after both.
    visual = yourdfpy.Visual(name=f"{name}_cylinder", origin=origin, material=grey,
                             geometry=yourdfpy.Geometry(cylinder=yourdfpy.Cylinder(radius=max(0.004, 0.08 * d), length=d)))
    robot.links.append(yourdfpy.Link(name=name, visuals=[visual]))
    robot.joints.append(yourdfpy.Joint(name=name, type="fixed", parent=ee_link, child=name, origin=np.eye(4)))
    return yourdfpy.URDF(robot=robot, build_scene_graph=True, load_meshes=False)
