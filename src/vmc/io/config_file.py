"""Configuration files: a TOML file -> `Config`, every field checked, and `Config` -> the same schema.

The file has up to ten tables; every key is optional and defaults to the book's set-up
(docs/model.md §1-4). Unknown tables or keys are refused, so a misspelt key never goes unnoticed.

    [arm]        urdf (a name in robots/ or a path, relative to this file), ee_link, extension
    [scene]      auto (derive box, cameras and, unless [arm] gives it, the extension from the arm's
                 reach), workspace = {low, high},
                 camera1 / camera2 = {position, look_at, focal_length, up}
    [lattice]    shape = [7, 12, 4]
    [schedules]  t_max, eps / eps_out / sigma / sigma_out = {initial, final[, t_max]}
    [init]       kind ("workspace" | "book"), a_range, theta_low, theta_high
    [learning]   metric ("balanced" | "euclidean"), max_theta_step (> 0, or false: unbounded),
                 min_delta_v, seeds, input_map ("lattice" | "gas"); for redundant arms null_space
                 ("none" | "learned"), null_space_gain, midrange_gain, null_space_explore;
                 rapid (true: vmc.beyond.rapid's shorter schedules, replayed targets, self-model)
    [sensors]    camera1 / camera2 = {pixels, mode, noise_std, centroid_precision, half_width, margin}
                 (vmc.world.sensors.SensorModel; a camera left out is an ideal pinhole)
    [rendered]   pixels, marker, samples, min_area, margin: cameras that render pictures and find the
                 marker in them (vmc.world.rendered.RenderedSensor, docs/cameras.md); not with [sensors]
    [relearn]    enabled (default true once the table is there) and any RelearnConfig field
    [gas]        the neural gas's λ schedules (vmc.beyond.neural_gas.GasConfig), with input_map = "gas"

Every Config field can be written; `config_to_toml` writes them all.

A bad value raises `ConfigError` with one line naming the file, the field and the allowed range,
e.g. `arm.toml: scene.camera1.focal_length must be > 0, got -0.05`. `load_config` also loads the
arm and checks the scene: the arm must reach the box, both cameras must see it, from different
directions (`vmc.world.scene.check_scene`). `config_to_toml` writes a Config back in this schema.
"""

from __future__ import annotations

import dataclasses
import math
import os
import stat
from pathlib import Path

from ..core import limits
from ..world.cameras import BOOK_CAMERAS, PinholeCamera, StereoPair
from ..model.config import INIT_KINDS, LATTICE_MIN, METRICS, Config, ConfigError, InitConfig, Schedule, Schedules, WorkSpace
from ..beyond.neural_gas import GasConfig
from ..beyond.relearn import RelearnConfig
from ..core.schedules import SCHEDULE_NAMES
from ..world.rendered import RenderedSensor
from ..world.sensors import SensorModel
from ..world.scene import auto_extension, auto_scene, check_init, check_scene
from ..world import gallery
from ..world.robot import ArmModel, RobotModelError

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

__all__ = ["Fields", "auto_scene", "check_config", "config_from_dict", "config_to_dict", "config_to_toml",
           "load_config", "merge_with_file", "read_toml", "scene_from_dict", "with_auto_scene"]

SCHEMA = {
    "arm": {"urdf", "ee_link", "extension"},
    "scene": {"auto", "workspace", "camera1", "camera2"},
    "lattice": {"shape"},
    "schedules": {"t_max", *SCHEDULE_NAMES},
    "init": {"kind", "a_range", "theta_low", "theta_high"},
    "learning": {"metric", "max_theta_step", "min_delta_v", "seeds", "input_map", "null_space_explore", "rapid"},
    # Beyond the book (docs/beyond-the-book.md): real sensors, fast re-learning, the neural gas.
    "sensors": {"camera1", "camera2"},
    "rendered": {f.name for f in dataclasses.fields(RenderedSensor)},
    "relearn": {"enabled", *(f.name for f in dataclasses.fields(RelearnConfig))},
    "gas": {f.name for f in dataclasses.fields(GasConfig)},
}
SENSOR_KEYS = {f.name for f in dataclasses.fields(SensorModel)}
# Redundant arms (vmc.model.redundant), when this vmc has them: learning.null_space ("none" | "learned"),
# null_space_gain and midrange_gain in [0, 1].
_REDUNDANT = tuple(f for f in ("null_space", "null_space_gain", "midrange_gain")
                   if f in {field.name for field in dataclasses.fields(Config)})
SCHEMA["learning"] |= set(_REDUNDANT)
CAMERA_KEYS = {"position", "look_at", "focal_length", "up"}
# The neighbourhood table is N x N floats, so N is capped (4096 nodes: 134 MB).
LATTICE_MAX_NODES = 4096
MAX_SEEDS = 64


class Fields:
    """Field checks that name `source: field` in every message (configuration files, sweep SPECs)."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, field: str, problem: str):
        raise ConfigError(f"{self.source}: {field} {problem}")

    def table(self, field: str, value, keys: set[str]) -> dict:
        if not isinstance(value, dict):
            self.fail(field, f"must be a table, got {_shown(value)}")
        unknown = sorted(set(value) - keys)
        if unknown:
            where = f"{field}." if field else ""
            self.fail(where + unknown[0], f"is not a known key (known here: {', '.join(sorted(keys))})")
        return value

    def number(self, field: str, value, *, low: float | None = None, high: float | None = None,
               low_open: bool = False, integer: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(field, f"must be a number, got {_shown(value)}")
        if not math.isfinite(value):
            self.fail(field, f"must be a finite number, got {value}")
        if integer and value != int(value):
            self.fail(field, f"must be a whole number, got {value}")
        rng = _range(low, high, low_open) if low is not None or high is not None else ""
        if low is not None and (value <= low if low_open else value < low):
            self.fail(field, f"must be {rng}, got {value}")
        if high is not None and value > high:
            self.fail(field, f"must be {rng}, got {value}")
        return int(value) if integer else float(value)

    def vector(self, field: str, value, n: int | None = 3) -> tuple[float, ...]:
        if not isinstance(value, (list, tuple)) or (n is not None and len(value) != n):
            count = f"{n} numbers" if n is not None else "a list of numbers"
            self.fail(field, f"must be {count} like [0.1, 0.2, 0.3], got {_shown(value)}")
        return tuple(self.number(f"{field}[{i}]", v) for i, v in enumerate(value))

    def text(self, field: str, value, choices=None) -> str:
        if not isinstance(value, str) or not value.strip():
            self.fail(field, f"must be a non-empty string, got {_shown(value)}")
        if choices is not None and value not in choices:
            self.fail(field, f"must be one of {', '.join(repr(c) for c in choices)}, got {value!r}")
        return value

    def flag(self, field: str, value) -> bool:
        if not isinstance(value, bool):
            self.fail(field, f"must be true or false, got {_shown(value)}")
        return value


def _range(low, high, low_open) -> str:
    def fmt(x) -> str:
        return str(int(x)) if float(x).is_integer() else f"{x:g}"

    if low is not None and high is not None:
        return f"in {'(' if low_open else '['}{fmt(low)}, {fmt(high)}]"
    if low is not None:
        return f"> {fmt(low)}" if low_open else f">= {fmt(low)}"
    return f"<= {fmt(high)}"


def _shown(value) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


# --- reading ---------------------------------------------------------------------------------------


def load_config(path: str | os.PathLike, *, auto: bool | None = None, seeds=None, check: bool = True,
                default_seeds=None) -> Config:
    """Read a TOML config file into a Config (see the module docstring for the schema).

    `auto` overrides `scene.auto`; `seeds` overrides `learning.seeds`, `default_seeds` stands in
    when the file gives none. With `check`, the arm is
    loaded and the scene checked (reach, visibility, depth). Raises ConfigError or
    RobotModelError with one line naming the file and the field.
    """
    path = Path(path)
    data = read_toml(path)
    if auto is not None:
        data.setdefault("scene", {})
        if isinstance(data["scene"], dict):
            data["scene"]["auto"] = bool(auto)
    if seeds is None and default_seeds is not None and not (
            isinstance(data.get("learning"), dict) and "seeds" in data["learning"]):
        seeds = default_seeds
    return config_from_dict(data, source=path.name, base_dir=path.parent, seeds=seeds, check_scene=check)


def read_toml(path: str | os.PathLike, what: str = "config file") -> dict:
    """A small TOML file (a configuration, a sweep's SPEC) as a dict, or one ConfigError line naming
    the file: missing, a folder or a device, too large, not UTF-8, not TOML, nested too deep."""
    path = Path(path)
    try:
        data = tomllib.loads(_config_text(path, what))
        limits.check_nesting(data, f"{path.name}: not valid TOML here")
    except limits.LimitError as exc:
        raise ConfigError(str(exc)) from None
    except RecursionError:
        raise ConfigError(f"{path.name}: not valid TOML here (nested deeper than {limits.NESTING})") from None
    except FileNotFoundError:
        raise ConfigError(f"{what} not found: {path}") from None
    except IsADirectoryError:
        raise ConfigError(f"{what} {path} is a folder") from None
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path.name}: not valid TOML ({str(exc).splitlines()[0]})") from None
    return data


def _config_text(path: Path, what: str = "config file") -> str:
    """The file's text: a regular file of at most `limits.CONFIG_FILE_BYTES` (never a device or FIFO)."""
    info = path.stat()
    if stat.S_ISDIR(info.st_mode):
        raise IsADirectoryError(path)
    if not stat.S_ISREG(info.st_mode):
        raise ConfigError(f"{what} {path} is not a regular file (a device, FIFO or socket)")
    with open(path, "rb") as f:
        data = f.read(limits.CONFIG_FILE_BYTES + 1)
    if len(data) > limits.CONFIG_FILE_BYTES:
        raise ConfigError(f"{what} {path} is larger than {limits.size_text(limits.CONFIG_FILE_BYTES)} "
                          f"(a configuration is kilobytes)")
    return data.decode("utf-8")


def config_from_dict(data: dict, *, source: str = "config", base_dir: str | os.PathLike | None = None,
                     seeds=None, check_scene: bool = True) -> Config:
    """A Config from the schema's nested dict (a parsed TOML file, or a saved map's header)."""
    f = Fields(source)
    f.table("", data, set(SCHEMA))
    sections = {name: f.table(name, data.get(name, {}), keys) for name, keys in SCHEMA.items()}
    changes: dict = {}

    arm = sections["arm"]
    if "urdf" in arm:
        changes["arm"] = _urdf(f, arm["urdf"], base_dir)
    if "ee_link" in arm:
        changes["ee_link"] = f.text("arm.ee_link", arm["ee_link"])
    if "extension" in arm:
        changes["extension"] = f.number("arm.extension", arm["extension"], low=-1e3, high=1e3)

    lattice = sections["lattice"]
    if "shape" in lattice:
        changes["lattice_shape"] = _lattice(f, lattice["shape"])

    changes["schedules"] = _schedules(f, sections["schedules"])

    init = sections["init"]
    init_values = {}
    if "kind" in init:
        init_values["kind"] = f.text("init.kind", init["kind"], INIT_KINDS)
    if "a_range" in init:
        init_values["a_range"] = f.number("init.a_range", init["a_range"], low=0, high=1e6)
    for key in ("theta_low", "theta_high"):
        if key in init:
            init_values[key] = f.vector(f"init.{key}", init[key], None)
    if init_values:
        changes["init"] = _build(f, "init", InitConfig, **init_values)

    learning = sections["learning"]
    if "metric" in learning:
        changes["metric"] = f.text("learning.metric", learning["metric"], METRICS)
    if "max_theta_step" in learning:
        value = learning["max_theta_step"]
        if value is False:
            changes["max_theta_step"] = None
        elif value is True:
            f.fail("learning.max_theta_step", "must be a number > 0 (radians) or false (unbounded), got true")
        else:
            changes["max_theta_step"] = f.number("learning.max_theta_step", value, low=0, low_open=True)
    if "rapid" in learning:
        from ..beyond.rapid import RapidConfig

        changes["rapid"] = RapidConfig() if f.flag("learning.rapid", learning["rapid"]) else None
    if "min_delta_v" in learning:
        changes["min_delta_v"] = f.number("learning.min_delta_v", learning["min_delta_v"], low=0, high=1)
    if "input_map" in learning:
        from ..model.config import INPUT_MAPS

        changes["input_map"] = f.text("learning.input_map", learning["input_map"], INPUT_MAPS)
    if "null_space_explore" in learning:
        changes["null_space_explore"] = f.number("learning.null_space_explore", learning["null_space_explore"],
                                                 low=0, high=10)
    sensors = sections["sensors"]
    if sensors:
        changes["sensors"] = tuple(_record(f, f"sensors.camera{i}", sensors[f"camera{i}"], SensorModel, SENSOR_KEYS)
                                   if f"camera{i}" in sensors else None for i in (1, 2))
    if sections["rendered"]:
        changes["rendered"] = _record(f, "rendered", sections["rendered"], RenderedSensor, SCHEMA["rendered"])
    relearn = dict(sections["relearn"])
    if relearn and f.flag("relearn.enabled", relearn.pop("enabled", True)):
        changes["relearn"] = _record(f, "relearn", relearn, RelearnConfig, SCHEMA["relearn"])
    if sections["gas"]:
        changes["gas"] = _record(f, "gas", sections["gas"], GasConfig, SCHEMA["gas"])
    if "null_space" in learning:
        from ..model.config import NULL_SPACE_MODES

        changes["null_space"] = f.text("learning.null_space", learning["null_space"], NULL_SPACE_MODES)
    for key in ("null_space_gain", "midrange_gain"):
        if key in learning:
            changes[key] = f.number(f"learning.{key}", learning[key], low=0, high=1)
    if seeds is None and "seeds" in learning:
        seeds = learning["seeds"]
        if isinstance(seeds, int) and not isinstance(seeds, bool):  # --seeds 3 is a count, a seed to Config
            f.fail("learning.seeds", _seeds_hint(seeds))
        if not isinstance(seeds, list) or not 1 <= len(seeds) <= MAX_SEEDS:
            f.fail("learning.seeds", f"must be a list of 1 to {MAX_SEEDS} whole numbers >= 0, got {_shown(seeds)}")
        seeds = [f.number(f"learning.seeds[{i}]", s, low=0, high=2**32 - 1, integer=True) for i, s in enumerate(seeds)]
    if seeds is not None:
        changes["seeds"] = tuple(seeds)

    scene = sections["scene"]
    auto = f.flag("scene.auto", scene["auto"]) if "auto" in scene else False
    workspace, cameras = scene_from_dict(scene, source=source)
    arm_model = None
    if auto or check_scene:
        arm_model = _load_arm(f, changes.get("arm", Config.arm), changes.get("ee_link", Config.ee_link))
    if auto:
        auto_box, auto_cameras = auto_scene(arm_model)
        workspace = workspace if "workspace" in scene else auto_box
        cameras = StereoPair(tuple(given if f"camera{i + 1}" in scene else derived for i, (given, derived)
                                   in enumerate(zip(cameras.cameras, auto_cameras.cameras))))
        if "extension" not in arm:  # the book's 0.05, scaled like its box
            changes["extension"] = auto_extension(arm_model)
    config = _build(f, "config", Config, workspace=workspace, cameras=cameras, **changes)
    if check_scene:
        check_config(config, source, arm=arm_model, reach=not (auto and "workspace" not in scene))
    return config


TOML_NAMES = {"arm": "arm", "theta_low": "init.theta_low", "theta_high": "init.theta_high", "extension": "arm.extension",
              "workspace": "scene.workspace"}
FLAG_NAMES = {"theta_low": "--theta-low", "theta_high": "--theta-high", "extension": "--extension",
              "workspace": "work space"}


def check_config(config: Config, source: str = "config", *, arm: ArmModel | None = None, reach: bool = True,
                 names: dict[str, str] = TOML_NAMES) -> None:
    """Check what needs the arm: joint counts, the extension, and the scene (reach, sight, depth)."""
    f = Fields(source)
    if arm is None:
        arm = _load_arm(f, config.arm, config.ee_link, names.get("arm"))
    try:
        limits.check_networks(len(config.seeds), config.n_nodes, arm.n_joints, f"{len(config.seeds)} seeds")
    except limits.LimitError as exc:
        f.fail(f"arm {arm.name} ({arm.n_joints} joints):", str(exc))
    for key in ("theta_low", "theta_high"):
        value = getattr(config.init, key)
        if value is not None and len(value) != arm.n_joints:
            f.fail(names[key], f"must have {arm.n_joints} values (one per joint), got {len(value)}")
    if not arm.last_segment_length + config.extension > 0:
        f.fail(names["extension"], f"must be > {-arm.last_segment_length:.4g} (the last segment is "
                                   f"{arm.last_segment_length:.4g} long), got {config.extension}")
    try:
        check_scene_fn(arm, config.workspace, config.cameras, field=names["workspace"], reach=reach)
        if config.init.kind == "workspace" and config.init.theta_low is None and config.init.theta_high is None:
            check_init(arm, config.workspace, config.n_nodes, field=names["workspace"])  # before init fails on it
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def with_auto_scene(config: Config, keep_extension: bool = False) -> Config:
    """`config` with the work space and cameras derived from its arm's reach (`auto_scene`), and the
    extension of its last segment too (`auto_extension`: the book's 0.05 scaled by the same reach)
    unless `keep_extension` (one given on the command line or in a file)."""
    arm = _load_arm(Fields("--auto-scene"), config.arm, config.ee_link, None)
    workspace, cameras = auto_scene(arm, n_nodes=config.n_nodes)
    extension = config.extension if keep_extension else auto_extension(arm)
    return config.replace(workspace=workspace, cameras=cameras, extension=extension)


def merge_with_file(path: str | os.PathLike, overrides: dict, *, schedule_values: dict | None = None,
                    t_max: float | None = None, auto: bool | None = None, seeds=None,
                    default_seeds=None) -> Config:
    """The config file at `path`, with `overrides` (Config fields given on the command line) on top.

    `schedule_values` (e.g. {"eps_initial": 0.8}) and `t_max` change the file's schedules value by
    value; `auto` overrides scene.auto, `seeds` learning.seeds (`default_seeds` if the file has
    none). The result is checked as a file is.
    """
    config = load_config(path, auto=auto, seeds=seeds, check=False, default_seeds=default_seeds)
    sch = config.schedules
    if schedule_values or t_max is not None:
        fields = {}
        for name in SCHEDULE_NAMES:
            s = getattr(sch, name)
            fields[name] = Schedule(schedule_values.get(f"{name}_initial", s.initial) if schedule_values else s.initial,
                                    schedule_values.get(f"{name}_final", s.final) if schedule_values else s.final,
                                    s.t_max if t_max is None else t_max, name)
        sch = Schedules(**fields)
    config = config.replace(schedules=sch, **overrides)
    if auto and ({"arm", "ee_link"} & set(overrides)):  # the scene of the arm given on the command line
        config = with_auto_scene(config, keep_extension="extension" in overrides or _file_has(path, "arm", "extension"))
    check_config(config, Path(path).name, names=FLAG_NAMES if overrides else TOML_NAMES)
    return config


def _file_has(path: str | os.PathLike, table: str, key: str) -> bool:
    """Whether the (already checked) TOML file at `path` sets `key` in `table`."""
    section = tomllib.loads(_config_text(Path(path))).get(table)
    return isinstance(section, dict) and key in section


check_scene_fn = check_scene  # `check_scene` is also a keyword argument above


def scene_from_dict(scene: dict, *, source: str = "config") -> tuple[WorkSpace, StereoPair]:
    """The work space and cameras of a [scene] table; missing parts are the book's."""
    f = Fields(source)
    f.table("scene", scene, SCHEMA["scene"])
    workspace = WorkSpace()
    if "workspace" in scene:
        box = f.table("scene.workspace", scene["workspace"], {"low", "high"})
        for key in ("low", "high"):
            if key not in box:
                f.fail(f"scene.workspace.{key}", "is missing (give both low and high)")
        low, high = f.vector("scene.workspace.low", box["low"]), f.vector("scene.workspace.high", box["high"])
        for axis, (lo, hi) in enumerate(zip(low, high)):
            if not hi > lo:
                f.fail(f"scene.workspace.high[{axis}]", f"must exceed low[{axis}] = {lo}, got {hi}")
        workspace = WorkSpace(low, high)
    cameras = list(BOOK_CAMERAS.cameras)
    for i in range(2):
        key = f"camera{i + 1}"
        if key not in scene:
            continue
        field = f"scene.{key}"
        cam = f.table(field, scene[key], CAMERA_KEYS)
        for needed in ("position", "look_at"):
            if needed not in cam:
                f.fail(f"{field}.{needed}", "is missing")
        values = {"position": f.vector(f"{field}.position", cam["position"]),
                  "look_at": f.vector(f"{field}.look_at", cam["look_at"])}
        if "focal_length" in cam:
            values["focal_length"] = f.number(f"{field}.focal_length", cam["focal_length"], low=0, low_open=True)
        if "up" in cam:
            values["up"] = f.vector(f"{field}.up", cam["up"])
        cameras[i] = _build(f, field, PinholeCamera, **values)
    return workspace, StereoPair(tuple(cameras))


def _urdf(f: Fields, value, base_dir) -> str:
    text = f.text("arm.urdf", value)
    candidate = Path(text).expanduser()
    if base_dir is not None and not candidate.is_absolute() and (Path(base_dir) / candidate).is_file():
        return str(Path(base_dir) / candidate)
    return text


def _load_arm(f: Fields, arm: str, ee_link: str, field: str | None = "arm") -> ArmModel:
    try:
        return ArmModel.from_urdf(arm, ee_link)
    except RobotModelError as exc:
        raise RobotModelError(f"{f.source}: {field + ': ' if field else ''}{exc}") from None


def _seeds_hint(n: int) -> str:
    """What a bare number for learning.seeds gets: --seeds N means N networks, Config(seeds=N) the
    one seed N, so neither is guessed."""
    if n < 1:
        return f"must be a list of seeds like [0, 1, 2], got {n}"
    count = ", ".join(map(str, range(n))) if n <= 4 else f"0, 1, ..., {n - 1}"
    return (f"must be a list of seeds, got the number {n}: [{n}] for one network of seed {n}, or "
            f"[{count}] for {n} network{'s' if n != 1 else ''} (as --seeds {n} makes)")


def _lattice(f: Fields, value) -> tuple[int, int, int]:
    if not isinstance(value, list) or len(value) != 3:
        f.fail("lattice.shape", f"must be three whole numbers like [7, 12, 4], got {_shown(value)}")
    shape = tuple(f.number(f"lattice.shape[{i}]", n, low=LATTICE_MIN, high=64, integer=True)
                  for i, n in enumerate(value))
    nodes = shape[0] * shape[1] * shape[2]
    if nodes > LATTICE_MAX_NODES:
        f.fail("lattice.shape", f"must have at most {LATTICE_MAX_NODES} nodes in all, got {nodes}")
    return shape


def _schedules(f: Fields, table: dict) -> Schedules:
    base = Schedules()
    t_max = f.number("schedules.t_max", table["t_max"], low=0, low_open=True) if "t_max" in table else None
    out = {}
    for name in SCHEDULE_NAMES:
        current = getattr(base, name)
        values = {"initial": current.initial, "final": current.final,
                  "t_max": current.t_max if t_max is None else t_max}
        if name in table:
            entry = f.table(f"schedules.{name}", table[name], {"initial", "final", "t_max"})
            high = 1.0 if name in ("eps", "eps_out") else 1e3
            for key in ("initial", "final"):
                if key in entry:
                    values[key] = f.number(f"schedules.{name}.{key}", entry[key], low=0, high=high)
            if "t_max" in entry:
                values["t_max"] = f.number(f"schedules.{name}.t_max", entry["t_max"], low=0, low_open=True)
        out[name] = _build(f, f"schedules.{name}", Schedule, values["initial"], values["final"], values["t_max"], name)
    return _build(f, "schedules", Schedules, **out)


def _record(f: Fields, field: str, table, cls, keys: set[str]):
    """A frozen dataclass (SensorModel, RelearnConfig, GasConfig) from a TOML table of its fields,
    each checked against the type of its default; the class checks the ranges."""
    f.table(field, table, keys)
    defaults = {d.name: d.default for d in dataclasses.fields(cls)}
    values = {}
    for key, value in table.items():
        if key not in defaults:
            continue
        default = defaults[key]
        if isinstance(default, bool):
            values[key] = f.flag(f"{field}.{key}", value)
        elif isinstance(default, str):
            values[key] = f.text(f"{field}.{key}", value)
        else:  # numbers, and None for "fit it" (SensorModel.half_width)
            values[key] = f.number(f"{field}.{key}", value, integer=isinstance(default, int))
    return _build(f, field, cls, **values)


def _build(f: Fields, field: str, cls, *args, **kwargs):
    """cls(...), with its own ValueError/ConfigError turned into one line naming the file."""
    try:
        return cls(*args, **kwargs)
    except ConfigError as exc:
        raise ConfigError(f"{f.source}: {exc}") from None
    except ValueError as exc:
        raise ConfigError(f"{f.source}: {field}: {exc}") from None


# --- writing ---------------------------------------------------------------------------------------


def config_to_dict(config: Config) -> dict:
    """The schema's nested dict for `config` (exact: floats survive JSON; TOML-compatible)."""
    def camera(cam: PinholeCamera) -> dict:
        return {"position": list(cam.position), "look_at": list(cam.look_at),
                "focal_length": cam.focal_length, "up": list(cam.up)}

    sch = config.schedules
    schedules = {"t_max": sch.eps.t_max}
    for name in SCHEDULE_NAMES:
        s = getattr(sch, name)
        schedules[name] = {"initial": s.initial, "final": s.final, "t_max": s.t_max}
    init = {"kind": config.init.kind}
    for key in ("a_range", "theta_low", "theta_high"):
        value = getattr(config.init, key)
        if value is not None:
            init[key] = list(value) if isinstance(value, tuple) else value
    return {
        "arm": {"urdf": str(config.arm), "ee_link": config.ee_link, "extension": config.extension},
        "scene": {"auto": False,
                  "workspace": {"low": list(config.workspace.low), "high": list(config.workspace.high)},
                  "camera1": camera(config.cameras.cameras[0]), "camera2": camera(config.cameras.cameras[1])},
        "lattice": {"shape": list(config.lattice_shape)},
        "schedules": schedules,
        "init": init,
        "learning": {"metric": config.metric,
                     "max_theta_step": False if config.max_theta_step is None else config.max_theta_step,
                     "min_delta_v": config.min_delta_v, "seeds": list(config.seeds),
                     "input_map": config.input_map, "null_space_explore": config.null_space_explore,
                     **({"rapid": True} if config.rapid is not None else {}),
                     **{key: getattr(config, key) for key in _REDUNDANT}},
        **({} if config.sensors is None else {"sensors": {
            f"camera{i + 1}": _fields_of(s) for i, s in enumerate(config.sensors) if s is not None}}),
        **({} if config.rendered is None else {"rendered": _fields_of(config.rendered)}),
        **({} if config.relearn is None else {"relearn": {"enabled": True, **_fields_of(config.relearn)}}),
        "gas": _fields_of(config.gas),
    }


def _fields_of(record) -> dict:
    """A frozen dataclass's fields as a TOML table (None, "fit it", is left out)."""
    return {k: v for k, v in dataclasses.asdict(record).items() if v is not None}


def config_to_toml(config: Config) -> str:
    """`config` as TOML text that `load_config` reads back to an equal Config."""
    lines = []

    def value(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        raise TypeError(type(v))

    for section, table in config_to_dict(config).items():
        lines.append(f"[{section}]")
        lines.extend(f"{k} = {value(v)}" for k, v in table.items())
        lines.append("")
    return "\n".join(lines)


def gallery_config(name: str, **fields):
    """The Config of gallery arm `name` in its automatic scene, its extension scaled with it unless
    `fields` give one (other Config fields as given)."""
    from ..model.config import Config
    from ..io.config_file import FLAG_NAMES, check_config, with_auto_scene

    entry = gallery.robot(name)
    config = with_auto_scene(Config(arm=str(entry.path), ee_link=entry.ee_link, **fields),
                             keep_extension="extension" in fields)
    check_config(config, f"robot {name}", reach=False, names=FLAG_NAMES)  # the auto scene guarantees reach
    return config
