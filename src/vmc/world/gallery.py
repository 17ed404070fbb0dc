"""Well-known arms by name (`--robot ur5`), from the example-robot-data package.

example-robot-data (an optional extra: `pip install -e '.[robots]'`) ships URDFs and meshes for
many robots; this module names the arms among them with a sensible end-effector link each. The
files are found where pip installed them; nothing is downloaded. A gallery robot always learns in
its own automatic scene (`vmc.world.scene.auto_scene`), since the book's box does not suit it.

    robot("ur5")            -> GalleryRobot (name, URDF path, end-effector link, what it is)
    available()             -> the GalleryRobots whose files are installed
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import os
from pathlib import Path

from .urdf import RobotModelError

DISTRIBUTION = "example-robot-data"
INSTALL_HINT = "pip install -e '.[robots]' (or pip install example-robot-data)"
# Where the package keeps its robots, inside its installed files.
_DATA_DIR = "cmeel.prefix/share/example-robot-data/robots"
ENV_DIR = "VMC_ROBOT_DATA"  # a folder of example-robot-data's robots/ to use instead


@dataclasses.dataclass(frozen=True)
class GalleryRobot:
    """One arm of the gallery: `urdf` relative to example-robot-data's robots/ folder."""

    name: str
    urdf: str
    ee_link: str
    about: str

    @property
    def path(self) -> Path:
        """The installed URDF file; RobotModelError (with how to install it) if it is not there."""
        folder = data_dir()
        if folder is None:
            raise RobotModelError(f"robot {self.name!r} comes from {DISTRIBUTION}, which is not installed: {INSTALL_HINT}")
        path = folder / self.urdf
        if not path.is_file():
            raise RobotModelError(f"robot {self.name!r}: {path} is missing from the installed {DISTRIBUTION}")
        return path


GALLERY: tuple[GalleryRobot, ...] = (
    GalleryRobot("ur3", "ur_description/urdf/ur3_robot.urdf", "tool0", "Universal Robots UR3"),
    GalleryRobot("ur5", "ur_description/urdf/ur5_robot.urdf", "tool0", "Universal Robots UR5"),
    GalleryRobot("ur10", "ur_description/urdf/ur10_robot.urdf", "tool0", "Universal Robots UR10"),
    GalleryRobot("panda", "panda_description/urdf/panda.urdf", "panda_hand_tcp",
                 "Franka Emika Panda (its fingers off the chain, held at their neutral opening)"),
    GalleryRobot("xarm7", "xarm_description/urdf/xarm7.urdf", "link_eef",
                 "UFACTORY xArm7 (end effector on the flange: extending mounts a tool)"),
    GalleryRobot("z1", "z1_description/urdf/z1.urdf", "link06", "Unitree Z1 (end effector on the flange; the gripper joint off the chain)"),
    GalleryRobot("jaco", "kinova_description/robots/kinova.urdf", "j2s6s200_end_effector",
                 "Kinova Jaco2 j2s6s200 (two fingers)"),
    GalleryRobot("so100", "so_arm_description/urdf/so100.urdf", "gripper",
                 "SO-100 (end effector on the wrist-roll axis; the jaw off the chain)"),
    GalleryRobot("so101", "so_arm_description/urdf/so101.urdf", "gripper_frame_link",
                 "SO-101 (the jaw off the chain)"),
    GalleryRobot("talos_left_arm", "talos_data/robots/talos_left_arm.urdf", "gripper_left_base_link",
                 "PAL Talos, left arm (its gripper's mimic joints off the chain)"),
    GalleryRobot("tiago_arm", "tiago_description/robots/tiago.urdf", "arm_tool_link",
                 "PAL Tiago, torso lift and arm (wheels, head and hand off the chain)"),
)
NAMES = tuple(r.name for r in GALLERY)


def data_dir() -> Path | None:
    """example-robot-data's robots/ folder, or None if the package is not installed."""
    if os.environ.get(ENV_DIR):
        folder = Path(os.environ[ENV_DIR]).expanduser()
        return folder if folder.is_dir() else None
    try:
        dist = importlib.metadata.distribution(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError:
        return None
    folder = Path(dist.locate_file(_DATA_DIR))
    return folder if folder.is_dir() else None


def robot(name: str) -> GalleryRobot:
    """The gallery arm called `name`; RobotModelError naming the known ones otherwise."""
    for entry in GALLERY:
        if entry.name == name:
            return entry
    raise RobotModelError(f"unknown robot {name!r}: the gallery has {', '.join(NAMES)} (vmc robots lists them)")


def available() -> list[GalleryRobot]:
    """The gallery arms whose URDF is installed (none without the extra)."""
    folder = data_dir()
    return [] if folder is None else [r for r in GALLERY if (folder / r.urdf).is_file()]


def listing() -> str:
    """`vmc robots`: the gallery with joint counts and end-effector links (or how to install it)."""
    from .robot import ArmModel

    installed = available()
    if not installed:
        return (f"The gallery ({', '.join(NAMES)}) comes from {DISTRIBUTION}, which is not installed.\n"
                f"Get it with: {INSTALL_HINT}")
    lines = [f"{'name':16s}{'joints':>7s}  {'end-effector link':24s}robot", ]
    for entry in installed:
        arm = ArmModel.from_urdf(entry.path, entry.ee_link)
        lines.append(f"{entry.name:16s}{arm.n_joints:7d}  {entry.ee_link:24s}{entry.about}")
    missing = sorted(set(NAMES) - {e.name for e in installed})
    lines.append(f"(from {data_dir()}; use: vmc curve --robot NAME, python -m app --robot NAME)"
                 + (f"; not in this {DISTRIBUTION}: {', '.join(missing)}" if missing else ""))
    return "\n".join(lines)
