"""What the app shows of its learner: `Snapshot` (a consistent copy for the scene and the panel),
`Reach` (reaching for one target with the learned map) and `Options` (the beyond-the-book
choices for the next network), made by `app.session.Session`."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vmc import Config, ConfigError, Schedules

ROBOTS = ("arm3", "arm5")  # the bundled arms; a custom URDF (--urdf / --config) is an extra entry
# Ideal pinhole images, or a sensor (vmc.world.sensors) reporting pixel centres, sub-pixel centroids, or
# unquantised coordinates with noise only.
SENSOR_KINDS = ("ideal", "center", "centroid", "exact")
_SENSOR_WORDS = {"center": "pixel centres", "centroid": "sub-pixel centroids", "exact": "no pixel grid"}
INPUT_MAPS = ("lattice", "gas")


@dataclasses.dataclass(frozen=True)
class Reach:
    """Reaching for one target with the learned map (gross move + corrections), no learning."""

    target: np.ndarray  # (3,)
    winner: int
    thetas: np.ndarray  # (corrections + 1, L)
    positions: np.ndarray  # (corrections + 1, 3), where the end effector went
    errors: np.ndarray  # (corrections + 1,), distance to the target after each move
    inside_workspace: bool
    target_u: np.ndarray  # (4,), the cameras' image of the target
    seen: np.ndarray  # (corrections + 1, 4), the cameras' images of the end effector


@dataclasses.dataclass(frozen=True)
class Options:
    """Beyond the book, chosen in the panel: they shape the *next* network (Reset, robot, seed)."""

    sensor: str = "ideal"  # one of SENSOR_KINDS, for both cameras
    pixels: int = 512  # pixels across each sensor
    noise_px: float = 0.0  # Gaussian image noise, in pixels
    relearn: bool = False  # fast re-learning after a change noticed from the cameras (vmc.beyond.relearn)
    rapid: bool = False  # rapid learning: head start, replayed targets, self-model (vmc.beyond.rapid)
    input_map: str = "lattice"  # "lattice" (Kohonen, the book) or "gas" (neural gas)

    def __post_init__(self):
        if self.sensor not in SENSOR_KINDS:
            raise ConfigError(f"sensor must be one of {list(SENSOR_KINDS)}, got {self.sensor!r}")
        if self.input_map not in INPUT_MAPS:
            raise ConfigError(f"input map must be one of {list(INPUT_MAPS)}, got {self.input_map!r}")
        for name in ("pixels", "noise_px"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(value):
                raise ConfigError(f"{name} must be a finite number, got {value!r}")
        if self.pixels != int(self.pixels) or not 2 <= self.pixels <= 1_000_000:
            raise ConfigError(f"pixels must be a whole number in 2..1000000, got {self.pixels}")
        if not 0 <= self.noise_px <= 100:
            raise ConfigError(f"image noise must lie in [0, 100] pixels, got {self.noise_px}")
        object.__setattr__(self, "pixels", int(self.pixels))
        object.__setattr__(self, "noise_px", float(self.noise_px))
        self.changes()  # the library checks what is left

    @classmethod
    def of(cls, config: Config) -> "Options":
        """The options a configuration was built with (what a loaded map or a --config file holds)."""
        sensor = next((s for s in (config.sensors or ()) if s is not None), None)
        return cls(sensor="ideal" if sensor is None else sensor.mode,
                   pixels=512 if sensor is None else sensor.pixels,
                   noise_px=0.0 if sensor is None else sensor.noise_std,
                   relearn=config.relearn is not None, input_map=config.input_map, rapid=config.rapid is not None)

    def changes(self) -> dict:
        """The Config fields these options set."""
        from vmc.beyond.rapid import RapidConfig
        from vmc.beyond.relearn import RelearnConfig
        from vmc.world.sensors import SensorModel

        sensors = None
        if self.sensor != "ideal":
            model = SensorModel(pixels=self.pixels, mode=self.sensor, noise_std=self.noise_px)
            sensors = (model, model)
        return {"sensors": sensors, "relearn": RelearnConfig() if self.relearn else None, "input_map": self.input_map,
                "rapid": RapidConfig() if self.rapid else None}

    def describe(self) -> str:
        cams = "ideal cameras" if self.sensor == "ideal" else (
            f"{self.pixels} px sensors ({_SENSOR_WORDS[self.sensor]}, noise {self.noise_px:g} px)")
        return ", ".join([("neural gas" if self.input_map == "gas" else "Kohonen lattice"), cams,
                          "fast re-learning" if self.relearn else "no fast re-learning"]
                         + (["rapid learning"] if self.rapid else []))


def describe_config(config: Config) -> str:
    """The beyond-the-book choices of a network's configuration, in words (for the panel)."""
    sensors = [s for s in (config.sensors or ()) if s is not None]
    cams = "ideal cameras" if not sensors else "; ".join(
        f"{s.pixels} px sensors ({s.mode}, noise {s.noise_std:g} px)" for s in dict.fromkeys(sensors))
    return ", ".join([f"{config.n_nodes}-node " + ("neural gas" if config.input_map == "gas" else "Kohonen lattice"),
                      cams, "fast re-learning" if config.relearn is not None else "no fast re-learning"]
                     + (["rapid learning"] if config.rapid is not None else []))


@dataclasses.dataclass(frozen=True)
class Snapshot:
    """A consistent copy of everything the scene and panel show (network 0)."""

    t: int
    generation: int  # bumped by every reset: a new network
    arm_version: int  # bumped whenever the arm model changes (reset, extend, restore)
    robot: str
    seed: int
    arm: object  # vmc.ArmModel (immutable)
    w: np.ndarray  # (N, 4)
    theta: np.ndarray  # (N, L)
    A: np.ndarray  # (N, L, 4)
    # The movement shown: the last learning step, or the reach for the dragged target.
    pose: np.ndarray | None  # (L,) joint angles the arm is drawn at
    target: np.ndarray | None  # (3,)
    gross: np.ndarray | None  # (3,) end effector after the gross move
    final: np.ndarray | None  # (3,) after the corrective move
    winner: int | None
    target_u: np.ndarray | None  # (4,)
    seen_gross: np.ndarray | None  # (4,)
    seen_final: np.ndarray | None  # (4,)
    reach: Reach | None
    # steps, and the error after the gross move, after 1 and after 2 corrections
    history: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    marks: tuple[tuple[int, str], ...]  # (step, "extend" | "restore" | "camera" | "noticed")
    schedules: Schedules
    schedule_values: dict
    running: bool
    speed: float | None  # steps/s, None = as fast as it goes
    rate: float  # measured steps/s
    extended: bool
    book: bool  # the "Reproduce the book" run is under way
    message: str
    message_id: int = 0  # bumped by every message, a repeated one too: the message line shows news
    message_at: float = 0.0  # when it was said (time.monotonic)
    reach_at: float = 0.0  # when the reach target last changed (time.monotonic)
    reach_target: np.ndarray | None = None  # (3,) the target reached for (also when no camera sees it)
    trace_point: int | None = None  # the point of the traced diagonal shown (while it plays)
    note: str = ""  # why a run has not started yet (the learner process preparing the rule)
    book_scene: str | None = None  # the book's figure whose scene this is ("11.7", "11.9"), else None
    previous: tuple | None = None  # (label, history) of the network before this one, for comparison
    base_arm: object = None  # vmc.ArmModel before any extension (the drawn tool extension runs from its tip)
    path: np.ndarray | None = None  # (M, 3) end effector along a traced path ("Trace the diagonal")
    path_targets: np.ndarray | None = None  # (M, 3) the path's targets
    # The scene the network lives in: the world's cameras now (a nudge moves them), its work space,
    # lattice shape and input map; the robots to choose from; the options for the next network.
    cameras: object = None  # vmc.StereoPair
    workspace: object = None  # vmc.WorkSpace
    lattice_shape: tuple = (7, 12, 4)
    input_map: str = "lattice"
    cameras_moved: bool = False
    robots: tuple = ROBOTS
    options: Options = Options()
    network: str = ""  # describe_config of the network shown
