"""One configuration object for a learner: lattice, arm, cameras, work space, schedules, init, seeds.

Everything is a frozen dataclass that checks itself on construction, so an impossible value is
refused with a one-line `ConfigError` naming the field and the allowed range, before any state
exists. The defaults are the book's set-up (docs/model.md §1-4) with the init that converges.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from ..core import limits
from ..world.cameras import BOOK_CAMERAS, PinholeCamera, StereoPair
from ..core.checks import ConfigError, number
from ..core.schedules import SCHEDULE_NAMES, Schedule, Schedules
from ..beyond.neural_gas import GasConfig
from ..beyond.rapid import RapidConfig
from ..beyond.relearn import RelearnConfig
from ..world.rendered import RenderedSensor
from ..world.sensors import SensorModel
from ..world.workspace import BOOK_LENGTH, BOX_EDGE_PAIRS, WorkSpace  # noqa: F401 (re-exported)


def _check_sizes(shape: tuple[int, int, int], seeds: int) -> None:
    """The lattice and the networks must fit this machine's memory (vmc.core.limits)."""
    nodes = math.prod(shape)
    try:
        limits.check_lattice(nodes, f"lattice_shape {shape}")
        limits.check_networks(seeds, nodes, 3, f"{seeds} seeds")
    except limits.LimitError as exc:
        raise ConfigError(str(exc)) from None


def _within(name: str, value: float, low: float, high: float) -> None:
    if not low <= value <= high:
        raise ConfigError(f"{name} must lie in [{low:g}, {high:g}], got {value!r}")


# The smallest size of a lattice axis, everywhere (Config, the command line, TOML): 1 makes a flat
# lattice (7 × 12 × 1) or a chain; the neural gas keeps its N nodes as N × 1 × 1.
LATTICE_MIN = 1

INIT_KINDS = ("workspace", "book")
METRICS = ("balanced", "euclidean")
INPUT_MAPS = ("lattice", "gas")
NULL_SPACE_MODES = ("none", "learned")


@dataclasses.dataclass(frozen=True)
class InitConfig:
    """How θ_r and A_r start (w_r always starts uniform over the image box of the work space).

    kind:
        "workspace" (default): θ_r uniform within the URDF's joint limits (for the bundled arms
            the elbow bends one way, so every node is on one branch), kept only where both
            cameras see the end effector inside the image box of the work space. The learner
            sees only its commanded angles and the camera images while it does this.
        "book": the literal text: θ_r uniform within the joint limits with the base joint facing
            forward (|θ1| < π/2, the end effector in front of the robot), A ±10.
    a_range: every entry of every A_r uniform in [-a_range, a_range]; None means the kind's
        default (1 for "workspace", 10 for "book").
    """

    kind: str = "workspace"
    a_range: float | None = None
    theta_low: tuple[float, ...] | None = None
    theta_high: tuple[float, ...] | None = None

    def __post_init__(self):
        if self.kind not in INIT_KINDS:
            raise ConfigError(f"unknown init kind {self.kind!r}; choose one of {list(INIT_KINDS)}")
        if self.a_range is not None:
            object.__setattr__(self, "a_range", number("init a_range", self.a_range, minimum=0))
            _within("init a_range", self.a_range, 0, limits.A_RANGE_MAX)
        for field in ("theta_low", "theta_high"):
            value = getattr(self, field)
            if value is not None:
                object.__setattr__(self, field, tuple(number(f"init {field}", v) for v in value))
                for v in value:
                    _within(f"init {field}", v, -limits.THETA_MAX, limits.THETA_MAX)
        low, high = self.theta_low, self.theta_high
        if low is not None and high is not None and len(low) == len(high):
            for j, (lo, hi) in enumerate(zip(low, high)):
                if not hi > lo:  # an empty box of initial angles: no pose could ever be drawn
                    raise ConfigError(f"init theta_high[{j}] must exceed theta_low[{j}] = {lo!r}, got {hi!r}")

    @property
    def a_scale(self) -> float:
        if self.a_range is not None:
            return self.a_range
        return 10.0 if self.kind == "book" else 1.0


@dataclasses.dataclass(frozen=True)
class Config:
    """Everything that defines a run. `seeds` gives one independent network per seed."""

    arm: str = "arm3"
    ee_link: str = "end_effector"
    lattice_shape: tuple[int, int, int] = (7, 12, 4)
    cameras: StereoPair = BOOK_CAMERAS
    workspace: WorkSpace = WorkSpace()
    schedules: Schedules = Schedules()
    init: InitConfig = InitConfig()
    seeds: tuple[int, ...] = (0,)
    # |Δv| below this (image length units) skips the A update of step 7 for that step (counted).
    min_delta_v: float = 1e-8
    # Distance in camera space, for the winner (step 3) and the Widrow-Hoff update (step 7):
    # "balanced" weighs each camera by the inverse spread of the presented targets' images in it,
    # so the small image of camera 2 counts as much as camera 1's; "euclidean" is the book's |·|.
    metric: str = "balanced"
    # Trust region of step 7: |θ* - θ_s| = |δ1 A_s (u - v_i)| is scaled down to at most this many
    # radians (joint-space norm); None is the book's unbounded step.
    max_theta_step: float | None = 0.5
    # Redundant arms, more joints than the 3 task dimensions (vmc.model.redundant, docs/redundant.md).
    # "learned": learn a forward Jacobian B_r (4 × L) per node from the moves the arm makes, and in
    # step 7 remove the part of A* in B_s's null space N_s: A* -= null_space_gain N_s A* (the
    # minimum-norm inverse of eq. 11.21), and pull θ* to mid-range within it: θ* -= midrange_gain
    # N_s (θ* - θ⁰) (eq. 11.17). "none": the book's rule. Nothing changes for a 3-joint arm.
    null_space: str = "learned"
    null_space_gain: float = 1.0
    midrange_gain: float = 0.0
    # With null_space="learned": one extra move per learning step, this many radians from θ_f in
    # a random direction of the learned null space; what the cameras see of it teaches B_r the
    # directions the corrective moves never take (0: no extra move, B_r then goes wrong).
    null_space_explore: float = 0.05
    # How much "extend the last segment" lengthens it (docs/model.md §1).
    extension: float = 0.05
    # Beyond the book (docs/beyond-the-book.md). Real cameras: one SensorModel (or None, ideal) per
    # camera, applied inside World.look/move (vmc.world.sensors); None: ideal pinhole images.
    sensors: tuple | None = None
    # Rendered cameras (vmc.world.rendered, docs/cameras.md): each camera renders its picture (the
    # arm's URDF geometry, a marker ball on the end effector, the target ball, the ground) and a
    # detector finds the balls in the pixels; None: pinhole images (with `sensors`, if given).
    rendered: RenderedSensor | None = None
    # Fast re-learning after a change noticed from the cameras (vmc.beyond.relearn); None: the book's rule.
    relearn: RelearnConfig | None = None
    # Rapid learning: shorter schedules, replayed targets, a self-model from the moves (vmc.beyond.rapid); None: the book's.
    rapid: RapidConfig | None = None
    # Input map: "lattice" (the book's Kohonen lattice) or "gas" (neural gas, vmc.beyond.neural_gas; the
    # node count is that of lattice_shape, its geometry unused); `gas` its λ schedules.
    input_map: str = "lattice"
    gas: GasConfig = GasConfig()

    def __post_init__(self):
        shape = tuple(self.lattice_shape)
        if len(shape) != 3:
            raise ConfigError(f"lattice_shape must have 3 sizes, got {self.lattice_shape!r}")
        shape = tuple(number("lattice_shape", n, minimum=LATTICE_MIN, integer=True) for n in shape)
        object.__setattr__(self, "lattice_shape", shape)
        seeds = (self.seeds,) if isinstance(self.seeds, (int, np.integer)) else tuple(self.seeds)
        if not seeds:
            raise ConfigError("seeds must hold at least one seed")
        seeds = tuple(number("seed", s, minimum=0, integer=True) for s in seeds)
        object.__setattr__(self, "seeds", seeds)
        _check_sizes(shape, len(seeds))
        object.__setattr__(self, "min_delta_v", number("min_delta_v", self.min_delta_v, minimum=0))
        if self.metric not in METRICS:
            raise ConfigError(f"unknown metric {self.metric!r}; choose one of {list(METRICS)}")
        if self.max_theta_step is not None:
            object.__setattr__(self, "max_theta_step",
                               number("max_theta_step", self.max_theta_step, positive=True))
        object.__setattr__(self, "extension", number("extension", self.extension))
        _within("extension", self.extension, -limits.EXTENSION_MAX, limits.EXTENSION_MAX)
        if self.null_space not in NULL_SPACE_MODES:
            raise ConfigError(f"unknown null_space {self.null_space!r}; choose one of {list(NULL_SPACE_MODES)}")
        for field in ("null_space_gain", "midrange_gain"):
            value = number(field, getattr(self, field), minimum=0)
            if value > 1:
                raise ConfigError(f"{field} must lie in [0, 1], got {value}")
            object.__setattr__(self, field, value)
        object.__setattr__(self, "null_space_explore", number("null_space_explore", self.null_space_explore, minimum=0))
        if self.sensors is not None:
            sensors = tuple(self.sensors)
            if len(sensors) != 2 or not all(x is None or isinstance(x, SensorModel) for x in sensors):
                raise ConfigError("sensors must be a pair of SensorModel (or None for an ideal camera)")
            object.__setattr__(self, "sensors", None if sensors == (None, None) else sensors)
        if self.rendered is not None:
            if not isinstance(self.rendered, RenderedSensor):
                raise ConfigError(f"rendered must be a RenderedSensor or None, got {self.rendered!r}")
            if self.sensors is not None:
                raise ConfigError("choose either sensors (pinhole images with pixels and noise) or rendered cameras, "
                                  "not both")
            self.rendered.check(self.workspace)
        if self.relearn is not None and not isinstance(self.relearn, RelearnConfig):
            raise ConfigError(f"relearn must be a RelearnConfig or None, got {self.relearn!r}")
        if self.rapid is not None and not isinstance(self.rapid, RapidConfig):
            raise ConfigError(f"rapid must be a RapidConfig or None, got {self.rapid!r}")
        if self.input_map not in INPUT_MAPS:
            raise ConfigError(f"unknown input_map {self.input_map!r}; choose one of {list(INPUT_MAPS)}")
        if not isinstance(self.gas, GasConfig):
            raise ConfigError(f"gas must be a GasConfig, got {self.gas!r}")
        if not isinstance(self.cameras, StereoPair):
            raise ConfigError("cameras must be a StereoPair of two PinholeCamera")
        for cam in self.cameras.cameras:
            if not isinstance(cam, PinholeCamera):
                raise ConfigError("cameras must be a StereoPair of two PinholeCamera")
            if not np.all(cam.in_front(self.workspace.corners())):
                raise ConfigError(f"camera at {cam.position} cannot see the whole work space (a corner lies behind it)")

    @classmethod
    def book(cls, **changes) -> "Config":
        """The literal text: book init (θ_r in front, A ±10), Euclidean camera space, no trust region,
        no null-space corrections."""
        return cls(**{**BOOK_RULE, **changes})

    def as_book(self) -> "Config":
        """This configuration (arm, scene, lattice, seeds, ...) with the literal text's rule."""
        return dataclasses.replace(self, **BOOK_RULE)

    @property
    def n_nodes(self) -> int:
        return int(np.prod(self.lattice_shape))

    def replace(self, **changes) -> "Config":
        return dataclasses.replace(self, **changes)

    def with_seeds(self, seeds: Sequence[int]) -> "Config":
        return dataclasses.replace(self, seeds=tuple(seeds))


# The literal text's rule (docs/model.md §7): what Config.book() and the variant "book" change.
BOOK_RULE = {"init": InitConfig(kind="book"), "metric": "euclidean", "max_theta_step": None, "null_space": "none"}
