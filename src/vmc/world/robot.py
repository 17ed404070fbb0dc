"""The robot arm: a serial chain as arrays, with batched forward kinematics.

`ArmModel.from_urdf` reads the chain from the root link to the end-effector link once
(vmc.world.urdf: the file checked, fixed joints folded into the origins around them). Forward
kinematics is then one pure, batched NumPy function of the joint angles: (N, L) -> (N, 3).

Lengthening the last segment (`ArmModel.lengthened`) gives a new model and the matching URDF for
the viewer; the original model is untouched, so "restoring" is keeping a reference to it.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from pathlib import Path

import numpy as np

from .urdf import (DEFAULT_EE_LINK, _ZERO_LENGTH, RobotModelError, _lengthened_urdf, _with_tool, load_urdf,
                   read_chain, robot_path)

__all__ = ["ArmModel", "DEFAULT_EE_LINK", "RobotModelError", "robot_path"]  # the URDF side: vmc.world.urdf


_COS_SIN_PHASE = np.array([0.0, np.pi / 2])
_MANY = 64  # above this many configurations, forward kinematics switches to batched BLAS products


@dataclasses.dataclass(frozen=True, eq=False)
class ArmModel:
    """A serial chain with L independent joints (the learner's), as arrays.

    The chain from the root to the end effector has M ≥ L movable joints: M - L of them mimic
    another joint (angle = multiplier · source + offset, as the URDF says), so they are not the
    learner's to command. Forward kinematics takes the L independent angles θ; the chain's angles
    are q = θ @ coupling.T + coupling_offset.

    Attributes:
        name: robot name from the URDF.
        joint_names: (L,) names of the independent movable joints on the chain, base to tip.
        origins: (M, 4, 4) transform from the previous movable joint's frame (after its motion)
            to this joint's frame, fixed joints in between folded in. The first is from the root.
        axes: (M, 3) unit joint axes in the joint frames.
        prismatic: (L,) True for prismatic independent joints (the rest turn).
        tip: (4, 4) transform from the last movable joint's frame to the end-effector link.
        lower, upper: (L,) joint limits (±inf for continuous joints).
        ee_link, root_link: link names.
        urdf: the yourdfpy.URDF this model was read from (for the viewer and the tests).
        extension: how much the last segment (or the tool, where it has zero length) has been
            lengthened relative to the file.
        chain_names: (M,) every movable joint on the chain, mimic ones included.
        chain_prismatic: (M,) which of them slide.
        coupling, coupling_offset: (M, L), (M,) the chain's angles from θ (None: q = θ).
        neutral: joint name -> the value joints off the chain are held at (within their limits).
        source: the URDF file read (meshes are looked for from there), or None.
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
    chain_names: tuple[str, ...] = ()
    chain_prismatic: np.ndarray | None = None
    coupling: np.ndarray | None = None
    coupling_offset: np.ndarray | None = None
    neutral: dict = dataclasses.field(default_factory=dict)
    source: Path | None = None

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def n_chain(self) -> int:
        return len(self.origins)

    @classmethod
    def from_urdf(cls, arm: str | os.PathLike | object, ee_link: str = DEFAULT_EE_LINK) -> "ArmModel":
        """Read the chain root -> `ee_link` from a URDF (name in robots/, path, or yourdfpy.URDF)."""
        if hasattr(arm, "robot") and hasattr(arm, "joint_map"):
            return cls._from_loaded(arm, ee_link)
        return dataclasses.replace(cls._from_loaded(load_urdf(arm), ee_link), source=robot_path(arm).resolve())

    @classmethod
    def _from_loaded(cls, urdf, ee_link: str, extension: float = 0.0) -> "ArmModel":
        return cls(**read_chain(urdf, ee_link), urdf=urdf, extension=extension)

    def chain_angles(self, theta: np.ndarray) -> np.ndarray:
        """The angles (..., M) of every movable joint on the chain, mimic joints following θ (..., L)."""
        theta = np.asarray(theta, dtype=float)
        if self.coupling is None:
            return theta
        return theta @ self.coupling.T + self.coupling_offset

    def urdf_configuration(self, theta: np.ndarray) -> dict[str, float]:
        """Joint name -> value for posing the whole URDF (yourdfpy's update_cfg) at θ (L,): the
        chain's independent joints at θ, every other actuated joint at its neutral value (mimic
        joints follow their source in yourdfpy itself)."""
        cfg = dict(self.neutral)
        cfg.update(zip(self.joint_names, (float(v) for v in np.asarray(theta, dtype=float).reshape(-1))))
        return cfg

    # --- forward kinematics -------------------------------------------------------------------

    def joint_transforms(self, theta: np.ndarray) -> np.ndarray:
        """Per-joint transforms origin_j @ motion_j(q_j) of the chain's M movable joints, (..., M, 4, 4).

        Each transform is linear in (1, cos q_j, sin q_j, q_j) with constant 4×4 coefficients
        (Rodrigues' formula for turning joints, a shift along the axis for prismatic ones), so all
        joints of all configurations come out of one matrix product.
        """
        return self._chain_transforms(self.chain_angles(theta))

    def _coefficients(self, q: np.ndarray) -> np.ndarray:
        """(..., M, 4): (1, cos q, sin q, q) per chain joint (sliding joints do not turn)."""
        coef = np.empty(q.shape + (4,))
        coef[..., 0] = 1.0
        # cos q and sin q = cos(q - π/2) in one call.
        turn = q if not self._any_prismatic else np.where(self._slides, 0.0, q)
        np.cos(turn[..., None] - _COS_SIN_PHASE, out=coef[..., 1:3])
        coef[..., 3] = q
        return coef

    def _chain_transforms(self, q: np.ndarray) -> np.ndarray:
        flat = np.matmul(self._coefficients(q)[..., None, :], self._basis)  # (..., M, 1, 16)
        return flat.reshape(q.shape + (4, 4))

    def forward(self, theta: np.ndarray) -> np.ndarray:
        """End-effector positions for joint angles `theta` (..., L): shape (..., 3)."""
        theta = np.asarray(theta, dtype=float)
        if theta.shape[-1:] != (self.n_joints,):
            raise ValueError(f"joint angles must have last dimension {self.n_joints}, got shape {theta.shape}")
        q = self.chain_angles(theta)
        n = theta.size // self.n_joints
        if n > _MANY:
            return self._forward_many(q.reshape(n, self.n_chain)).reshape(theta.shape[:-1] + (3,))
        t = self._chain_transforms(q)
        # Apply the chain to the tip point from the end backwards: M small mat-vec products.
        # (Stacked products of single matrices: the result for one configuration does not
        # depend on how many others are computed with it, which keeps lockstep runs exact.)
        p = self.tip[:, 3:]
        for j in range(self.n_chain - 1, -1, -1):
            p = t[..., j, :, :] @ p
        return p[..., :3, 0]

    def _forward_many(self, q: np.ndarray) -> np.ndarray:
        """forward() for many configurations, chain angles (n, M): one BLAS product per joint, then the chain."""
        n, M = q.shape
        t = np.matmul(np.swapaxes(self._coefficients(q), 0, 1), self._basis).reshape(M, n, 4, 4)
        p = np.broadcast_to(self.tip[:3, 3], (n, 3))
        for j in range(M - 1, -1, -1):
            p = np.einsum("nij,nj->ni", t[j, :, :3, :3], p) + t[j, :, :3, 3]
        return p

    # --- the end effector as a multilinear function of (1, cos q_j, sin q_j) -----------------
    #
    # Each joint transform is linear in its coefficients (1, cos q, sin q) (turning) or (1, q)
    # (sliding), so the homogeneous end-effector position is a sum over products of one
    # coefficient per joint: p = features(θ) @ position_tensor. For one or a few configurations
    # of a short chain this is fewer array operations than chaining 4×4 products, and any fixed
    # linear map after it (the cameras) folds into the tensor. It has 3^M terms, so long chains
    # use forward() instead (World.move decides by `n_terms`).

    @functools.cached_property
    def _term_columns(self) -> tuple:
        return tuple(np.array([0, 3]) if slide else slice(0, 3) for slide in self._slides)

    @property
    def n_terms(self) -> int:
        """How many products position_features has: 3 per turning joint times 2 per sliding one."""
        return int(np.prod([2 if slide else 3 for slide in self._slides]))

    @functools.cached_property
    def position_tensor(self) -> np.ndarray:
        """(T, 4): homogeneous end-effector position = position_features(θ) @ position_tensor."""
        basis = self._basis.reshape(self.n_chain, 4, 4, 4)  # joint, coefficient, 4 × 4
        q = self.tip[:, 3]
        for j in range(self.n_chain - 1, -1, -1):
            q = np.einsum("bik,...k->b...i", basis[j][self._term_columns[j]], q)
        return q.reshape(-1, 4)

    def position_features(self, theta: np.ndarray) -> np.ndarray:
        """(..., T): the products of one coefficient per chain joint that position_tensor weighs."""
        q = self.chain_angles(theta)
        coef = self._coefficients(q)
        cols = self._term_columns
        features = coef[..., 0, :][..., cols[0]]
        for j in range(1, self.n_chain):
            terms = coef[..., j, :][..., cols[j]]
            features = (features[..., :, None] * terms[..., None, :]).reshape(q.shape[:-1] + (-1,))
        return features

    def frames(self, theta: np.ndarray) -> np.ndarray:
        """World transforms of every movable chain joint's frame and the end effector, (..., M + 1, 4, 4)."""
        t = self.joint_transforms(theta)
        out = np.empty(t.shape[:-3] + (self.n_chain + 1, 4, 4))
        acc = np.broadcast_to(np.eye(4), t.shape[:-3] + (4, 4))
        for j in range(self.n_chain):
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
    def _slides(self) -> np.ndarray:
        return self.prismatic if self.chain_prismatic is None else self.chain_prismatic

    @functools.cached_property
    def _any_prismatic(self) -> bool:
        return bool(self._slides.any())

    @functools.cached_property
    def _basis(self) -> np.ndarray:
        """(M, 4, 16): origin_j @ motion_j = Σ_b coef_b · basis[j, b], coef = (1, cos, sin, q)."""
        basis = np.zeros((self.n_chain, 4, 4, 4))
        for j, (axis, slide) in enumerate(zip(self.axes, self._slides)):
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
        return basis.reshape(self.n_chain, 4, 16)

    # --- reach and lengthening ----------------------------------------------------------------

    @property
    def last_segment_length(self) -> float:
        return float(np.linalg.norm(self.tip[:3, 3]))

    @property
    def tool_direction(self) -> np.ndarray:
        """(3,) unit vector, in the last movable joint's frame, along which extending lengthens the arm:
        last joint → end effector, or — where those coincide — the end-effector frame's z axis
        (a flange's tool axis), so extending a zero-length last segment mounts a longer tool."""
        length = self.last_segment_length
        return self.tip[:3, 3] / length if length > _ZERO_LENGTH else self.tip[:3, 2].copy()

    def lengthened(self, d: float = 0.05) -> "ArmModel":
        """A new model whose last segment (last movable joint -> end effector) is `d` longer.

        The URDF is rebuilt to match: the fixed joints between the last movable joint and the
        end-effector link are stretched along the segment, and cylinder visuals lying along it
        grow with it, so the viewer shows the longer arm. A zero-length last segment (the end
        effector on the last joint's axis, as on most flanges) gets a tool of length d instead,
        along the end-effector frame's z axis, drawn as a cylinder.
        """
        d = float(d)
        length = self.last_segment_length
        if not np.isfinite(d):
            raise ValueError(f"extension must be finite, got {d}")
        if length + d <= 0:
            raise ValueError(f"extension {d} would make the last segment ({length:.4f}) non-positive")
        direction = self.tool_direction
        if length > _ZERO_LENGTH:
            urdf = _lengthened_urdf(self.urdf, self.chain_names[-1], self.ee_link, direction, d)
        else:
            urdf = _with_tool(self.urdf, self.ee_link, self.tip[:3, :3].T @ direction, d)
        tip = self.tip.copy()
        tip[:3, 3] += d * direction
        return dataclasses.replace(self, tip=tip, urdf=urdf, extension=self.extension + d)

    def urdf_string(self) -> str:
        """The URDF (as XML text) of this model, lengthening included."""
        text = self.urdf.write_xml_string()
        return text.decode() if isinstance(text, bytes) else text
