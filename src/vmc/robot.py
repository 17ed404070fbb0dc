"""The robot arm: a serial chain read once from a URDF file, with batched forward kinematics.

`ArmModel.from_urdf` walks the chain from the root link to the end-effector link with yourdfpy,
folds fixed joints into the origins around them and stores the chain as arrays. Forward
kinematics is then one pure, batched NumPy function of the joint angles: (N, L) -> (N, 3).

Lengthening the last segment (`ArmModel.lengthened`) gives a new model and the matching URDF for
the viewer; the original model is untouched, so "restoring" is keeping a reference to it.
"""

from __future__ import annotations

import copy
import functools
import dataclasses
import os
from pathlib import Path

import numpy as np

from .checks import first_line as _first_line

ROBOTS_DIR = Path(os.environ.get("VMC_ROBOTS_DIR", Path(__file__).resolve().parents[2] / "robots"))
DEFAULT_EE_LINK = "end_effector"

_MOVABLE = ("revolute", "continuous", "prismatic")
_COS_SIN_PHASE = np.array([0.0, np.pi / 2])
_MANY = 64  # above this many configurations, forward kinematics switches to batched BLAS products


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
        etree.parse(str(path), parser=etree.XMLParser(recover=False, remove_comments=True))
    except etree.XMLSyntaxError as exc:
        raise RobotModelError(f"malformed URDF {path}: {exc}") from None
    except OSError as exc:
        raise RobotModelError(f"cannot read URDF {path}: {exc}") from None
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


@dataclasses.dataclass(frozen=True, eq=False)
class ArmModel:
    """A serial chain of L movable joints, as arrays.

    Attributes:
        name: robot name from the URDF.
        joint_names: (L,) names of the movable joints, base to tip.
        origins: (L, 4, 4) transform from the previous movable joint's frame (after its motion)
            to this joint's frame, fixed joints in between folded in. The first is from the root.
        axes: (L, 3) unit joint axes in the joint frames.
        prismatic: (L,) True for prismatic joints (the rest turn).
        tip: (4, 4) transform from the last movable joint's frame to the end-effector link.
        lower, upper: (L,) joint limits (±inf for continuous joints).
        ee_link, root_link: link names.
        urdf: the yourdfpy.URDF this model was read from (for the viewer and the tests).
        extension: how much the last segment has been lengthened relative to the file.
    """

    name: str
    joint_names: tuple[str, ...]
    origins: np.ndarray
    axes: np.ndarray
    prismatic: np.ndarray
    tip: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    ee_link: str
    root_link: str
    urdf: object
    extension: float = 0.0

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @classmethod
    def from_urdf(cls, arm: str | os.PathLike | object, ee_link: str = DEFAULT_EE_LINK) -> "ArmModel":
        """Read the chain root -> `ee_link` from a URDF (name in robots/, path, or yourdfpy.URDF)."""
        urdf = arm if hasattr(arm, "robot") and hasattr(arm, "joint_map") else load_urdf(arm)
        return cls._from_loaded(urdf, ee_link)

    @classmethod
    def _from_loaded(cls, urdf, ee_link: str, extension: float = 0.0) -> "ArmModel":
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
        if not any(j.type in _MOVABLE for j in chain):
            raise RobotModelError(f"no movable joint on the chain from {root!r} to {ee_link!r}")

        origins, axes, prismatic, names, lower, upper = [], [], [], [], [], []
        pending = np.eye(4)
        for joint in chain:
            origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, dtype=float)
            pending = pending @ origin
            if joint.type == "fixed":
                continue
            origins.append(pending)
            axes.append(_unit_axis(joint))
            prismatic.append(joint.type == "prismatic")
            names.append(joint.name)
            lim = joint.limit
            if joint.type == "continuous" or lim is None or lim.lower is None or lim.upper is None:
                lower.append(-np.inf)
                upper.append(np.inf)
            else:
                lower.append(float(lim.lower))
                upper.append(float(lim.upper))
            pending = np.eye(4)
        return cls(
            name=robot.name,
            joint_names=tuple(names),
            origins=np.array(origins),
            axes=np.array(axes),
            prismatic=np.array(prismatic, dtype=bool),
            tip=pending,
            lower=np.array(lower),
            upper=np.array(upper),
            ee_link=ee_link,
            root_link=root,
            urdf=urdf,
            extension=extension,
        )

    # --- forward kinematics -------------------------------------------------------------------

    def joint_transforms(self, theta: np.ndarray) -> np.ndarray:
        """Per-joint transforms origin_j @ motion_j(theta_j), shape (..., L, 4, 4).

        Each transform is linear in (1, cos θ_j, sin θ_j, θ_j) with constant 4×4 coefficients
        (Rodrigues' formula for turning joints, a shift along the axis for prismatic ones), so all
        joints of all configurations come out of one matrix product.
        """
        theta = np.asarray(theta, dtype=float)
        coef = np.empty(theta.shape + (4,))
        coef[..., 0] = 1.0
        # cos θ and sin θ = cos(θ - π/2) in one call; prismatic joints do not turn.
        turn = theta if not self._any_prismatic else np.where(self.prismatic, 0.0, theta)
        np.cos(turn[..., None] - _COS_SIN_PHASE, out=coef[..., 1:3])
        coef[..., 3] = theta
        flat = np.matmul(coef[..., None, :], self._basis)  # (..., L, 1, 16)
        return flat.reshape(theta.shape + (4, 4))

    def forward(self, theta: np.ndarray) -> np.ndarray:
        """End-effector positions for joint angles `theta` (..., L): shape (..., 3)."""
        theta = np.asarray(theta, dtype=float)
        if theta.shape[-1:] != (self.n_joints,):
            raise ValueError(f"joint angles must have last dimension {self.n_joints}, got shape {theta.shape}")
        n = theta.size // self.n_joints
        if n > _MANY:
            return self._forward_many(theta.reshape(n, self.n_joints)).reshape(theta.shape[:-1] + (3,))
        t = self.joint_transforms(theta)
        # Apply the chain to the tip point from the end backwards: L small mat-vec products.
        # (Stacked products of single matrices: the result for one configuration does not
        # depend on how many others are computed with it, which keeps lockstep runs exact.)
        p = self.tip[:, 3:]
        for j in range(self.n_joints - 1, -1, -1):
            p = t[..., j, :, :] @ p
        return p[..., :3, 0]

    def _forward_many(self, theta: np.ndarray) -> np.ndarray:
        """forward() for many configurations (n, L): one BLAS product per joint, then the chain."""
        n, L = theta.shape
        coef = np.empty((L, n, 4))
        coef[..., 0] = 1.0
        turn = theta.T if not self._any_prismatic else np.where(self.prismatic[:, None], 0.0, theta.T)
        np.cos(turn[..., None] - _COS_SIN_PHASE, out=coef[..., 1:3])
        coef[..., 3] = theta.T
        t = np.matmul(coef, self._basis).reshape(L, n, 4, 4)
        p = np.broadcast_to(self.tip[:3, 3], (n, 3))
        for j in range(L - 1, -1, -1):
            p = np.einsum("nij,nj->ni", t[j, :, :3, :3], p) + t[j, :, :3, 3]
        return p

    # --- the end effector as a multilinear function of (1, cos θ_j, sin θ_j) -----------------
    #
    # Each joint transform is linear in its coefficients (1, cos θ, sin θ) (turning) or (1, θ)
    # (sliding), so the homogeneous end-effector position is a sum over products of one
    # coefficient per joint: p = features(θ) @ position_tensor. For one or a few configurations
    # this is fewer array operations than chaining 4×4 products, and any fixed linear map after
    # it (the cameras) folds into the tensor.

    @functools.cached_property
    def _term_columns(self) -> tuple:
        return tuple(np.array([0, 3]) if slide else slice(0, 3) for slide in self.prismatic)

    @functools.cached_property
    def position_tensor(self) -> np.ndarray:
        """(T, 4): homogeneous end-effector position = position_features(θ) @ position_tensor."""
        basis = self._basis.reshape(self.n_joints, 4, 4, 4)  # joint, coefficient, 4 × 4
        q = self.tip[:, 3]
        for j in range(self.n_joints - 1, -1, -1):
            q = np.einsum("bik,...k->b...i", basis[j][self._term_columns[j]], q)
        return q.reshape(-1, 4)

    def position_features(self, theta: np.ndarray) -> np.ndarray:
        """(..., T): the products of one coefficient per joint that position_tensor weighs."""
        theta = np.asarray(theta, dtype=float)
        coef = np.empty(theta.shape + (4,))
        coef[..., 0] = 1.0
        turn = theta if not self._any_prismatic else np.where(self.prismatic, 0.0, theta)
        np.cos(turn[..., None] - _COS_SIN_PHASE, out=coef[..., 1:3])
        if self._any_prismatic:
            coef[..., 3] = theta
        cols = self._term_columns
        features = coef[..., 0, :][..., cols[0]]
        for j in range(1, self.n_joints):
            terms = coef[..., j, :][..., cols[j]]
            features = (features[..., :, None] * terms[..., None, :]).reshape(theta.shape[:-1] + (-1,))
        return features

    def frames(self, theta: np.ndarray) -> np.ndarray:
        """World transforms of every movable joint frame and the end effector, (..., L + 1, 4, 4)."""
        t = self.joint_transforms(np.asarray(theta, dtype=float))
        out = np.empty(t.shape[:-3] + (self.n_joints + 1, 4, 4))
        acc = np.broadcast_to(np.eye(4), t.shape[:-3] + (4, 4))
        for j in range(self.n_joints):
            acc = acc @ t[..., j, :, :]
            out[..., j, :, :] = acc
        out[..., -1, :, :] = acc @ self.tip
        return out

    def jacobian(self, theta: np.ndarray, step: float = 1e-6) -> np.ndarray:
        """Numerical dp/dtheta (..., 3, L) by central differences (evaluation and tests only)."""
        theta = np.asarray(theta, dtype=float)
        eye = np.eye(self.n_joints) * step
        plus = self.forward(theta[..., None, :] + eye)
        minus = self.forward(theta[..., None, :] - eye)
        return np.swapaxes((plus - minus) / (2 * step), -1, -2)

    @functools.cached_property
    def _any_prismatic(self) -> bool:
        return bool(self.prismatic.any())

    @functools.cached_property
    def _basis(self) -> np.ndarray:
        """(L, 4, 16): origin_j @ motion_j = Σ_b coef_b · basis[j, b], coef = (1, cos, sin, θ)."""
        basis = np.zeros((self.n_joints, 4, 4, 4))
        for j, (axis, slide) in enumerate(zip(self.axes, self.prismatic)):
            skew = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
            outer = np.outer(axis, axis)
            basis[j, 0, 3, 3] = 1.0
            if slide:
                basis[j, 0, :3, :3] = np.eye(3)
                basis[j, 3, :3, 3] = axis
            else:
                basis[j, 0, :3, :3] = outer
                basis[j, 1, :3, :3] = np.eye(3) - outer
                basis[j, 2, :3, :3] = skew
            basis[j] = self.origins[j] @ basis[j]
        return basis.reshape(self.n_joints, 4, 16)

    # --- reach and lengthening ----------------------------------------------------------------

    @property
    def last_segment_length(self) -> float:
        return float(np.linalg.norm(self.tip[:3, 3]))

    def lengthened(self, d: float = 0.05) -> "ArmModel":
        """A new model whose last segment (last movable joint -> end effector) is `d` longer.

        The URDF is rebuilt to match: the fixed joints between the last movable joint and the
        end-effector link are stretched along the segment, and cylinder visuals lying along it
        grow with it, so the viewer shows the longer arm.
        """
        d = float(d)
        length = self.last_segment_length
        if not np.isfinite(d):
            raise ValueError(f"extension must be finite, got {d}")
        if length == 0:
            raise RobotModelError("the last segment has zero length; there is nothing to lengthen")
        if length + d <= 0:
            raise ValueError(f"extension {d} would make the last segment ({length:.4f}) non-positive")
        direction = self.tip[:3, 3] / length
        urdf = _lengthened_urdf(self.urdf, self.joint_names[-1], self.ee_link, direction, d)
        tip = self.tip.copy()
        tip[:3, 3] += d * direction
        return dataclasses.replace(self, tip=tip, urdf=urdf, extension=self.extension + d)

    def urdf_string(self) -> str:
        """The URDF (as XML text) of this model, lengthening included."""
        text = self.urdf.write_xml_string()
        return text.decode() if isinstance(text, bytes) else text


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
