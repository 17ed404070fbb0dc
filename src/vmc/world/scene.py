"""What an arm can reach and what the cameras can see: scene checks and the automatic scene.

These use ground truth (the arm model, the camera poses) to check a set-up before learning, and
to derive one (`auto_scene`); the learner itself never calls them.

- `unreachable(arm, workspace)`: points of the box no joint configuration within the limits
  reaches (random poses, refined by damped least squares, so "unreachable" is precise).
- `check_scene(arm, workspace, cameras)`: raises ConfigError (one line) for a box the arm cannot
  reach, a camera that cannot see it, or two cameras that cannot tell depth.
- `auto_scene(arm)`: the book's box and cameras (docs/model.md §1), scaled to the arm's reach and moved
  to its base, shrunk until the arm reaches all of the box.
- `auto_extension(arm)`: the book's extension of the last segment (0.05), scaled by the same reach.
"""

from __future__ import annotations

import numpy as np

from ..core import limits
from .cameras import BOOK_CAMERAS, PinholeCamera, StereoPair
from ..core.checks import ConfigError
from .workspace import WorkSpace
from .robot import ArmModel

BOOK_WORKSPACE = WorkSpace()
# The book arm's horizontal reach from its base axis (segments 2 and 3: 0.31 + 0.33).
BOOK_REACH = 0.64
# How much the book lengthens its arm's last segment (docs/model.md §1): 7.8 % of BOOK_REACH.
BOOK_EXTENSION = 0.05
# A box point counts as reached within this fraction of the box's longest edge.
REACH_TOLERANCE = 1e-3
# A scene is refused when more than this fraction of the box is out of reach.
MAX_UNREACHABLE = 0.01
# Unbounded joints are sampled in [-π, π] (turning) or [-1, 1] length units (sliding).
_FREE_TURN, _FREE_SLIDE = np.pi, 1.0
# The learner's init draws at most this many random poses and keeps those that put the end
# effector in the work space (vmc.model.initial.sample_poses: 400 batches of 4096); a box is refused when
# the expected number kept is below this many times the nodes it needs.
INIT_POSES, INIT_MARGIN = 400 * 4096, 5.0


def joint_box(arm: ArmModel) -> tuple[np.ndarray, np.ndarray]:
    """Sampling bounds (L,), (L,) of the joints: the URDF limits, or a default where unbounded."""
    free = np.where(arm.prismatic, _FREE_SLIDE, _FREE_TURN)
    low = np.where(np.isfinite(arm.lower), arm.lower, -free)
    high = np.where(np.isfinite(arm.upper), arm.upper, free)
    return low, high


def random_poses(arm: ArmModel, n: int, rng: np.random.Generator) -> np.ndarray:
    low, high = joint_box(arm)
    return low + rng.random((n, arm.n_joints)) * (high - low)


def init_box(arm: ArmModel) -> tuple[np.ndarray, np.ndarray]:
    """The joint bounds the learner's init draws from (vmc.model.initial.initial_state): the limits, with a
    turning base joint kept to the front half (±π/2)."""
    low, high = joint_box(arm)
    if not arm.prismatic[0]:
        low[0], high[0] = max(low[0], -np.pi / 2), min(high[0], np.pi / 2)
    return low, high


def init_fraction(arm: ArmModel, workspace: WorkSpace, samples: int = 20_000) -> float:
    """Which fraction of the learner's random initial poses puts the end effector inside the box."""
    low, high = init_box(arm)
    poses = low + np.random.default_rng(4).random((samples, arm.n_joints)) * (high - low)
    return float(np.mean(workspace.contains(arm.forward(poses))))


def check_init(arm: ArmModel, workspace: WorkSpace, n_nodes: int = 336, field: str = "work space") -> None:
    """ConfigError if the learner's init would not find `n_nodes` poses inside the box (with a margin)."""
    fraction = init_fraction(arm, workspace)
    needed = INIT_MARGIN * n_nodes / INIT_POSES
    if fraction < needed:
        raise ConfigError(
            f"the {field} {_rounded(workspace.low)}..{_rounded(workspace.high)} is too small a part of what the "
            f"arm reaches: {100 * fraction:.3f} % of random poses within the joint limits end inside it, and "
            f"the initial lattice needs {100 * needed:.3f} %; make it larger")


def _rounded(point) -> tuple:
    return tuple(round(float(x), 3) for x in point)


def base_point(arm: ArmModel) -> np.ndarray:
    """Where the chain starts to move: the first movable joint's origin (3,)."""
    return arm.origins[0][:3, 3].copy()


def closest_reach(arm: ArmModel, points: np.ndarray, *, samples: int = 4000, iterations: int = 25,
                  rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
    """For each point (M, 3): the joint angles (M, L) within limits that come closest, and the distance (M,).

    Starts from the nearest of `samples` random poses and refines by damped least squares on the
    numerical Jacobian, clipped to the joint limits.
    """
    rng = np.random.default_rng(0) if rng is None else rng
    points = np.asarray(points, dtype=float)
    poses = random_poses(arm, samples, rng)
    ends = arm.forward(poses)
    low, high = joint_box(arm)
    # Nearest sample for each point, in chunks (memory M x samples).
    theta = np.empty((len(points), arm.n_joints))
    e2 = (ends * ends).sum(-1)
    for i in range(0, len(points), 256):
        p = points[i:i + 256]
        d2 = e2[None, :] - 2 * p @ ends.T + (p * p).sum(-1)[:, None]
        theta[i:i + 256] = poses[d2.argmin(axis=1)]
    damping = 1e-6
    err = points - arm.forward(theta)  # (M, 3)
    for _ in range(iterations):
        J = arm.jacobian(theta)  # (M, 3, L)
        JJt = J @ np.swapaxes(J, 1, 2) + damping * np.eye(3)
        step = (np.swapaxes(J, 1, 2) @ np.linalg.solve(JJt, err[..., None]))[..., 0]
        # Do not let one step wrap a joint far round (keeps the refinement local).
        step *= np.minimum(1.0, 0.5 / np.maximum(np.abs(step).max(-1, keepdims=True), 1e-300))
        theta = np.clip(theta + step, low, high)
        previous, err = err, points - arm.forward(theta)
        if np.abs(previous - err).max() < 1e-9:  # converged (reached, or stuck at a limit)
            break
    return theta, np.linalg.norm(err, axis=-1)


def unreachable(arm: ArmModel, workspace: WorkSpace, n_probe: int = 400,
                rng: np.random.Generator | None = None, retries: int = 3) -> tuple[float, np.ndarray]:
    """(fraction of the box out of reach, the worst probe point (3,)); probes: corners + random."""
    rng = np.random.default_rng(1) if rng is None else rng
    probes = np.concatenate([workspace.corners(), workspace.sample(rng, n_probe - 8)])
    _, dist = closest_reach(arm, probes, rng=rng)
    tol = REACH_TOLERANCE * workspace.length
    for _ in range(retries):  # a refinement can stall at a joint limit: retry those from other poses
        missed = np.flatnonzero(dist > tol)
        if not len(missed):
            break
        dist[missed] = np.minimum(dist[missed], closest_reach(arm, probes[missed], rng=rng)[1])
    return float(np.mean(dist > tol)), probes[int(dist.argmax())]


def check_scene(arm: ArmModel, workspace: WorkSpace, cameras: StereoPair, field: str = "work space",
                reach: bool = True) -> None:
    """Raise ConfigError if the arm cannot reach the box (with `reach`) or the cameras cannot see it in depth."""
    _check_joints(arm, 4096)  # the learner's first poses are drawn 4096 at a time
    for i, cam in enumerate(cameras.cameras, start=1):
        behind = ~cam.in_front(workspace.corners())
        if behind.any():
            corner = tuple(round(float(c), 4) for c in workspace.corners()[int(np.argmax(behind))])
            raise ConfigError(f"camera {i} at {cam.position} cannot see the {field}: corner {corner} lies behind it")
    # Two views pin down a 3-D point only if they look from different directions: the image
    # Jacobian du/dx (4 x 3) must have full rank 3 all over the box.
    probes = np.concatenate([workspace.corners(), [(np.asarray(workspace.low) + workspace.high) / 2]])
    h = 1e-4 * workspace.length
    J = np.stack([(cameras.see(probes + h * e) - cameras.see(probes - h * e)) / (2 * h) for e in np.eye(3)], -1)
    # Each camera's 2 x 3 block scaled to unit size, so a camera close to the box does not hide
    # the other: what counts is the angle between the views, not their magnification.
    J = np.concatenate([J[:, :2] / np.linalg.norm(J[:, :2], axis=(1, 2), keepdims=True),
                        J[:, 2:] / np.linalg.norm(J[:, 2:], axis=(1, 2), keepdims=True)], axis=1)
    s = np.linalg.svd(J, compute_uv=False)  # (P, 3)
    if np.any(s[:, 2] < 1e-3 * s[:, 0]):
        raise ConfigError(f"the two cameras see the {field} along the same line of sight: depth cannot be "
                          f"told (place them at an angle, like the book's front and side cameras)")
    if not reach:
        return
    fraction, worst = unreachable(arm, workspace)
    if fraction > MAX_UNREACHABLE:
        raise ConfigError(
            f"the arm cannot reach {100 * fraction:.0f} % of the {field} {workspace.low}..{workspace.high} "
            f"(e.g. {tuple(round(float(x), 3) for x in worst)}); shrink or move it, or let vmc derive one (--auto-scene, or scene.auto = true)")


def horizontal_reach(arm: ArmModel, samples: int = 20_000) -> float:
    """The largest horizontal distance of the end effector from the base's vertical axis."""
    ends = arm.forward(random_poses(arm, samples, np.random.default_rng(2)))
    return float(np.linalg.norm((ends - base_point(arm))[:, :2], axis=-1).max())


def auto_extension(arm: ArmModel) -> float:
    """The book's extension (0.05) as the same share of `arm`'s horizontal reach (0.05 / 0.64): what
    "extend the last segment" adds in an automatic scene, which scales the book's box by that reach
    too. The book's 0.05 on a 0.25-reach SO-100 would be a fifth of its box; this is as visible a
    change to the learner as the book's. Three significant figures (the book's arm: 0.05)."""
    value = BOOK_EXTENSION * horizontal_reach(arm) / BOOK_REACH
    return float(f"{value:.3g}")


# Where auto_scene looks for the box centre, in units of the book scale from the base: the book's
# centre (0.3, 0, 0.115) first, then further out, in and up (for arms with a hole round the base).
_CENTRE_X = (0.3, 0.35, 0.25, 0.4, 0.45, 0.5)
_CENTRE_Z = (0.115, 0.15, 0.08, 0.2, 0.25)


def _check_joints(arm: ArmModel, samples: int) -> None:
    """Sampling `samples` poses of the arm must fit this machine's memory (vmc.core.limits)."""
    try:
        limits.check_joints(arm.n_joints, samples, f"arm {arm.name}")
    except limits.LimitError as exc:
        raise ConfigError(str(exc)) from None


def auto_scene(arm: ArmModel, shrink: float = 0.85, tries: int = 12, n_nodes: int = 336) -> tuple[WorkSpace, StereoPair]:
    """A work-space box and two cameras for `arm`, scaled like the book's set-up.

    The book's box and camera poses are scaled by s = (the arm's horizontal reach / 0.64, the
    book arm's) and moved to the arm's base (the first movable joint), so for the book's arm this
    is the book's scene. If the arm cannot reach all of that box, the box (the book's shape) is
    moved out, in or up and then shrunk until it can; the cameras keep their pose relative to the
    box (focal length 0.05, so images are as large as the book's). A box is only proposed if the
    learner's init will find its `n_nodes` initial poses in it (`check_init`). Raises ConfigError
    if no box in front of the base can be reached.
    """
    _check_joints(arm, 20_000)
    base = base_point(arm)
    scale = horizontal_reach(arm) / BOOK_REACH
    if not scale > 1e-6:
        raise ConfigError(f"auto scene: arm {arm.name!r} does not reach away from its base")
    book_low, book_high = np.asarray(BOOK_WORKSPACE.low), np.asarray(BOOK_WORKSPACE.high)
    book_centre = (book_low + book_high) / 2
    # A cheap first look: a 3 x 3 x 3 grid of the box against the voxels (of edge `far`) that
    # 10 000 random end-effector positions fall in; a box with a grid point that has no reached
    # voxel next to it (a hole, or beyond reach) is skipped.
    far = 0.1 * scale * BOOK_REACH
    cloud = arm.forward(random_poses(arm, 10_000, np.random.default_rng(3)))
    reached = set(map(tuple, np.unique(np.floor(cloud / far).astype(np.int64), axis=0).tolist()))
    grid = np.stack(np.meshgrid(*([np.array([-1.0, 0.0, 1.0])] * 3), indexing="ij"), -1).reshape(-1, 3)
    around = [tuple(o) for o in grid.astype(np.int64).tolist()]

    def plausible(centre, half):
        cells = np.floor((centre + grid * half) / far).astype(np.int64).tolist()
        return all(any((c[0] + o[0], c[1] + o[1], c[2] + o[2]) in reached for o in around) for c in cells)

    # Besides the book's places: where the learner's random initial poses put the end effector
    # most (for arms that mostly reach elsewhere, like a humanoid's arm hanging at its side).
    low, high = init_box(arm)
    initial = arm.forward(low + np.random.default_rng(5).random((10_000, arm.n_joints)) * (high - low))
    centres = [base + scale * np.array([cx, 0.0, cz]) for cz in _CENTRE_Z for cx in _CENTRE_X]
    centres.append(np.median(initial, axis=0))
    half, box_scale = scale * (book_high - book_low) / 2, scale
    for _ in range(tries):
        for centre in centres:
            if not plausible(centre, half):
                continue
            box = WorkSpace(tuple(centre - half), tuple(centre + half))
            if init_fraction(arm, box) < INIT_MARGIN * n_nodes / INIT_POSES:
                continue  # the learner's init would not find its poses in it
            if unreachable(arm, box, n_probe=24, retries=1)[0] > 0:  # a closer look
                continue
            if unreachable(arm, box, n_probe=200)[0] <= MAX_UNREACHABLE / 2:
                return box, _cameras_for(centre, box_scale, book_centre)
        half, box_scale = half * shrink, box_scale * shrink
    raise ConfigError(f"auto scene: arm {arm.name!r} reaches no box of the book's shape in front of its base "
                      f"that its random initial poses fill; give the work space explicitly")


def _cameras_for(centre: np.ndarray, box_scale: float, book_centre: np.ndarray) -> StereoPair:
    """The book's cameras, posed relative to a box centred at `centre` scaled by `box_scale`."""
    cameras = []
    for cam in BOOK_CAMERAS.cameras:
        cameras.append(PinholeCamera(position=tuple(centre + box_scale * (np.asarray(cam.position) - book_centre)),
                                     look_at=tuple(centre + box_scale * (np.asarray(cam.look_at) - book_centre)),
                                     focal_length=cam.focal_length, up=cam.up))
    return StereoPair(tuple(cameras))
