"""The arm of a saved map, read without yourdfpy: for commands that only move it (`vmc reach`).

A map stores the arm's chain arrays (vmc.io.maps) and its URDF text. Loading yourdfpy (and
trimesh, scipy with it) to read that text takes most of a second; the names the arm model needs
besides the arrays (robot, joints, root link) come out of the text with the standard library's
XML parser, checked strictly against the arrays. The yourdfpy model is built only when something
asks for it (the viewer, lengthening the last segment): `LazyURDF`.
"""

from __future__ import annotations

import io
import xml.etree.ElementTree as ElementTree

import numpy as np

from ..core.checks import first_line as _first_line
from .robot import ArmModel
from .urdf import _MOVABLE, RobotModelError


class LazyURDF:
    """Stands in for a yourdfpy.URDF and becomes one on first use (any attribute)."""

    def __init__(self, text: str, mesh_dir: str = ""):
        self._text, self._mesh_dir, self._urdf = text, mesh_dir, None

    def resolve(self):
        """The yourdfpy.URDF of the text (loaded once)."""
        if self._urdf is None:
            import yourdfpy

            try:
                self._urdf = yourdfpy.URDF.load(io.BytesIO(self._text.encode("utf-8")), build_scene_graph=True,
                                                load_meshes=False, mesh_dir=self._mesh_dir)
            except Exception as exc:  # lxml and friends: say it is the saved URDF that is bad
                raise RobotModelError(f"the saved URDF is malformed ({_first_line(exc)})") from None
        return self._urdf

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self.resolve(), name)


def chain_names(text: str, ee_link: str) -> tuple[str, tuple[str, ...], str]:
    """(robot name, movable joint names root -> tip, root link) of the chain to `ee_link` in URDF text.

    Raises RobotModelError (one line) for malformed XML, a missing link, a loop, two parents, an
    unsupported joint type on the chain or a chain without movable joints.
    """
    try:
        robot = ElementTree.fromstring(text)
    except ElementTree.ParseError as exc:
        raise RobotModelError(f"the saved URDF is malformed ({exc})") from None
    if robot.tag != "robot":
        raise RobotModelError(f"the saved URDF is malformed (root element <{robot.tag}>, not <robot>)")
    links = {link.get("name") for link in robot.findall("link")}
    if ee_link not in links:
        raise RobotModelError(f"end-effector link {ee_link!r} not in the saved URDF (links: {sorted(map(str, links))})")
    parent_joint = {}
    for joint in robot.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None or joint.get("name") is None or joint.get("type") is None:
            raise RobotModelError(f"the saved URDF is malformed (joint {joint.get('name')!r} lacks a name, "
                                  f"type, parent or child)")
        child_link = child.get("link")
        if child_link in parent_joint:
            raise RobotModelError(f"the saved URDF is not a tree: link {child_link!r} has two parent joints")
        parent_joint[child_link] = (joint.get("name"), joint.get("type"), parent.get("link"))
    names, link, seen = [], ee_link, {ee_link}
    while link in parent_joint:
        name, kind, link = parent_joint[link]
        if kind not in _MOVABLE + ("fixed",):
            raise RobotModelError(f"joint {name!r} of type {kind!r} on the chain to {ee_link!r} is not supported "
                                  f"(revolute, continuous, prismatic, fixed)")
        if link in seen:
            raise RobotModelError(f"the saved URDF has a kinematic loop through link {link!r}")
        seen.add(link)
        if kind != "fixed":
            names.append(name)
    if not names:
        raise RobotModelError(f"no movable joint on the chain from {link!r} to {ee_link!r}")
    return str(robot.get("name")), tuple(reversed(names)), link


def arm_from_saved(text: str, ee_link: str, arrays: dict[str, np.ndarray], mesh_dir: str = "") -> ArmModel | None:
    """The ArmModel of a map: its chain arrays (origins, axes, prismatic, tip, lower, upper) and
    the names from its URDF text; the yourdfpy model loads only when used. None for a URDF with
    mimic joints, whose coupling only the full reader (vmc.world.robot) works out."""
    if any(joint.find("mimic") is not None for joint in _joints(text)):
        return None
    name, joints, root = chain_names(text, ee_link)
    L = len(joints)
    shapes = {"origins": (L, 4, 4), "axes": (L, 3), "prismatic": (L,), "tip": (4, 4), "lower": (L,), "upper": (L,)}
    for key, shape in shapes.items():
        value = arrays[key]
        if value.shape != shape or value.dtype.kind not in ("b" if key == "prismatic" else "f"):
            raise RobotModelError(f"arm array {key!r} is {value.dtype}{list(value.shape)}, the saved URDF's "
                                  f"{L}-joint chain needs {list(shape)}")
    return ArmModel(name=name, joint_names=joints, ee_link=ee_link, root_link=root, urdf=LazyURDF(text, mesh_dir),
                    chain_names=joints, chain_prismatic=np.array(arrays["prismatic"]),
                    **{key: np.array(arrays[key]) for key in shapes})


def _joints(text: str) -> list:
    try:
        return ElementTree.fromstring(text).findall("joint")
    except ElementTree.ParseError as exc:
        raise RobotModelError(f"the saved URDF is malformed ({exc})") from None
