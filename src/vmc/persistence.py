"""Saved maps: a trained learner in one `.npz` file, and back, bit for bit.

A map file is an uncompressed NumPy `.npz` archive (a zip file, every member CRC-checked) with:

- `header`: a JSON text with the format name ("vmc-map") and version, the configuration (every
  field of the `Config` dataclasses, see `encode`), the step count, the arm extension, the camera
  poses, the random generators' states (`bit_generator.state`) and where the URDF came from;
- `urdf`: the URDF text of the unextended arm, so a map loads without the original file;
- `arm/...`: the arm's chain arrays, so the loaded arm moves exactly as the saved one did;
- `state/...`: every array of the learner's state (w, theta, A, metric, guard_count, ...).

Saving writes to a temporary file in the same folder and renames it over the target
(`os.replace`), so a crash mid-save leaves the old file intact. Loading checks everything before
building the new learner and raises `MapFileError` (one line) for a missing, truncated, corrupted,
foreign or newer-version file; it never touches an existing learner.

The app calls `safe_map_path(folder, name)` on every name a browser sends: only plain file names
are accepted, so nothing can be read or written outside the maps folder.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import re
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from .cameras import StereoPair
from .checks import first_line as _first_line
from .config import Config, ConfigError
from .learner import Learner
from .robot import ArmModel, RobotModelError
from .world import World

FORMAT = "vmc-map"
FORMAT_VERSION = 1
SUFFIX = ".npz"

# The learner's state: arrays with a leading network axis K, the step count and the generators.
CORE_STATE = ("w", "theta", "A", "metric", "guard_count", "unseen_count", "diverged_at")
# Learner attributes that are not state: rebuilt from the configuration, or saved on their own.
_NOT_STATE = {"config", "world", "last", "train_rngs", "eval_rngs", "coords", "_k", "_d2", "K", "N", "L"}
# State added after map format 1 began: a map without it starts from the fresh learner's value.
# (The catch-up ring of fast re-learning: the last steps before an alarm, empty in an older map.)
_LATER_STATE = ("relearn.past_",)
_ARM_ARRAYS = ("origins", "axes", "prismatic", "tip", "lower", "upper")
_MAX_NAME = 128
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._ -]*$")


class MapFileError(ValueError):
    """A map file that cannot be saved or loaded; the message names the file and the problem."""


# --- names from the browser ------------------------------------------------------------------


def safe_map_path(folder: str | os.PathLike, name: str) -> Path:
    """The path of map `name` inside `folder`; `name` must be a plain file name, never a path.

    Letters, digits, '.', '_', '-' and spaces, starting with a letter or digit, at most 128
    characters; `.npz` is added when missing. Raises MapFileError otherwise (e.g. "../x",
    "/etc/passwd", "a/b", "", ".hidden", names with NUL or backslashes).
    """
    if not isinstance(name, str):
        raise MapFileError(f"map name must be text, got {type(name).__name__}")
    shown = name if len(name) <= 40 else name[:37] + "..."
    if not name.strip():
        raise MapFileError("map name is empty")
    if len(name) > _MAX_NAME:
        raise MapFileError(f"map name {shown!r} is longer than {_MAX_NAME} characters")
    if not _NAME_RE.match(name) or name != name.strip() or ".." in name:
        raise MapFileError(
            f"map name {shown!r} is not a plain file name (letters, digits, '.', '_', '-', spaces; "
            f"no paths, no leading dot)")
    if not name.lower().endswith(SUFFIX):
        name += SUFFIX
    root = Path(folder).resolve()
    path = (root / name).resolve()
    if path.parent != root:  # belt and braces: the checks above already rule this out
        raise MapFileError(f"map name {shown!r} leads outside the maps folder")
    return path


def list_maps(folder: str | os.PathLike) -> list[str]:
    """File names of the maps in `folder` (plain names, sorted); [] if the folder does not exist."""
    root = Path(folder)
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir()
                  if p.is_file() and p.suffix == SUFFIX and _NAME_RE.match(p.name))


# --- saving ------------------------------------------------------------------------------------


def learner_state(learner: Learner) -> tuple[dict[str, np.ndarray], dict]:
    """The learner's state: (arrays, JSON values), keyed by attribute name.

    Every ndarray attribute of the learner is state (w, theta, A, metric, counters, ...), and so
    is every array, generator or plain value held by its helper objects (e.g. the redundant arm's
    learned Jacobians, `redundancy.B`), keyed "helper.name"; their methods are wiring and are
    rebuilt with the learner. Plain values go through `encode`.
    """
    arrays, values = {}, {}
    for name, value in vars(learner).items():
        if name in _NOT_STATE:
            continue
        if isinstance(value, np.ndarray):
            arrays[name] = value
        elif value is None or isinstance(value, (bool, int, float, str, np.integer, np.floating)):
            values[name] = encode(value)
        elif hasattr(value, "__dict__") and not dataclasses.is_dataclass(value):
            for sub, sub_value in vars(value).items():
                key = f"{name}.{sub}"
                if isinstance(sub_value, np.ndarray):
                    arrays[key] = sub_value
                elif callable(sub_value) and not isinstance(sub_value, np.random.Generator):
                    continue  # wiring (e.g. a bound world.move), rebuilt with the learner
                else:
                    values[key] = encode(sub_value, where=f"learner.{key}")
    for name in CORE_STATE:
        if name not in arrays:
            raise MapFileError(f"cannot save: the learner has no {name!r} array")
    return arrays, values


def live_state(learner: Learner) -> dict:
    """Everything a running learner changes, as picklable values: to carry it to a copy of the same
    learner in another process and back (`set_live_state`; the app's learner process).

    The state of `learner_state`, the step count, the generators' states, the last movement, and
    what a person may change while it runs: the schedules, the arm's extension and the cameras.
    The configuration's other fields and the arm itself are the copy's business (`map_bytes`).
    """
    world = learner.world
    arrays, values = learner_state(learner)
    sensors = getattr(world, "sensors", None)
    return {
        "arrays": {name: np.array(value, copy=True) for name, value in arrays.items()},
        "values": values,
        "t": int(learner.t),
        "train_rngs": [g.bit_generator.state for g in learner.train_rngs],
        "eval_rngs": [g.bit_generator.state for g in learner.eval_rngs],
        "sensor_rng": None if sensors is None else sensors.rng.bit_generator.state,
        "last": learner.last,
        "schedules": learner.config.schedules,
        "extension": float(world.arm.extension - world.base_arm.extension) if world.extended else None,
        "cameras": world.cameras,
    }


def set_live_state(learner: Learner, state: dict) -> None:
    """Make `learner` (a copy of the one `state` came from) continue exactly where that one was.

    Arrays are copied into the learner's own (helpers that hold them keep seeing the same
    objects); a changed extension lengthens or restores the arm, changed cameras replace the
    world's (the original pair itself when they are equal to it, so `cameras_moved` stays right).
    """
    for name, value in state["arrays"].items():
        owner, _, attr = name.rpartition(".")
        target = getattr(learner, owner) if owner else learner
        current = getattr(target, attr, None)
        if isinstance(current, np.ndarray) and current.shape == value.shape and current.dtype == value.dtype:
            np.copyto(current, value)
        else:
            setattr(target, attr, np.array(value, copy=True))
    for name, value in state["values"].items():
        owner, _, attr = name.rpartition(".")
        setattr(getattr(learner, owner) if owner else learner, attr, decode(value))
    learner.t = int(state["t"])
    for generators, states in ((learner.train_rngs, state["train_rngs"]), (learner.eval_rngs, state["eval_rngs"])):
        for g, s in zip(generators, states, strict=True):
            g.bit_generator.state = s
    world = learner.world
    if state["sensor_rng"] is not None and getattr(world, "sensors", None) is not None:
        world.sensors.rng.bit_generator.state = state["sensor_rng"]
    learner.last = state["last"]
    if state["schedules"] != learner.config.schedules:
        learner.set_schedules(state["schedules"])
    extension = state["extension"]
    now = float(world.arm.extension - world.base_arm.extension) if world.extended else None
    if extension != now:
        learner.restore_segment() if extension is None else learner.extend_last_segment(extension)
    cameras = state["cameras"]
    if cameras != world.cameras:
        world.set_cameras(world.base_cameras if cameras == world.base_cameras else cameras)


def map_bytes(learner: Learner, *, allow_diverged: bool = False) -> bytes:
    """The map file's content for `learner` (what `save_learner` writes)."""
    if learner.diverged.any() and not allow_diverged:
        idx = np.flatnonzero(learner.diverged)
        where = ", ".join(f"seed {learner.config.seeds[i]} at step {learner.diverged_at[i]}" for i in idx)
        raise MapFileError(f"not saving: learning diverged ({where}); Reset, or save with allow_diverged")
    world = learner.world
    base = world.base_arm
    arrays, values = learner_state(learner)
    sensors = getattr(world, "sensors", None)
    header = {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "config": encode(learner.config, where="config"),
        "t": int(learner.t),
        "extension": float(world.arm.extension - base.extension) if world.extended else None,
        "cameras": encode(world.cameras, where="cameras"),
        "sensor_rng": None if sensors is None else sensors.rng.bit_generator.state,
        "ee_link": base.ee_link,
        "urdf_source": str(learner.config.arm),
        "train_rngs": [g.bit_generator.state for g in learner.train_rngs],
        "eval_rngs": [g.bit_generator.state for g in learner.eval_rngs],
        "values": values,
    }
    members = {"header": np.array(json.dumps(header)), "urdf": np.array(_text(base.urdf_string()))}
    for name in _ARM_ARRAYS:
        members[f"arm/{name}"] = np.asarray(getattr(base, name))
    for name, value in arrays.items():
        members[f"state/{name}"] = value
    buffer = io.BytesIO()
    np.savez(buffer, **members)
    return buffer.getvalue()


def save_learner(learner: Learner, path: str | os.PathLike, *, allow_diverged: bool = False) -> Path:
    """Write `learner` to `path` (".npz" is added if missing) atomically; returns the path written.

    A diverged learner is refused (MapFileError) unless `allow_diverged`, so a good map is never
    overwritten by a broken one. The app calls this with its session lock held, so the state is
    consistent (it takes a few milliseconds).
    """
    path = Path(path)
    if path.suffix.lower() != SUFFIX:
        path = path.with_name(path.name + SUFFIX)
    data = map_bytes(learner, allow_diverged=allow_diverged)
    folder = path.parent
    if not folder.is_dir():
        raise MapFileError(f"cannot save map {path}: folder {folder} does not exist")
    if path.is_dir():
        raise MapFileError(f"cannot save map {path}: it is a folder")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise MapFileError(f"cannot save map {path}: {exc.strerror or exc}") from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        _remove(tmp)
        raise MapFileError(f"cannot save map {path}: {exc.strerror or exc}") from None
    except BaseException:
        _remove(tmp)
        raise
    return path


# --- plain values as JSON (configuration dataclasses included) -----------------------------------


def encode(value, where: str = "value"):
    """A JSON-ready form of `value`: numbers, text, None, lists, tuples, dicts, generators (their
    state) and vmc dataclasses."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, tuple):
        return {"__tuple__": [encode(v, where) for v in value]}
    if isinstance(value, list):
        return [encode(v, where) for v in value]
    if isinstance(value, dict) and all(isinstance(k, str) for k in value):
        return {"__dict__": {k: encode(v, where) for k, v in value.items()}}
    if isinstance(value, np.random.Generator):
        return {"__generator__": value.bit_generator.state}
    if isinstance(value, np.ndarray) and value.size <= 10_000:
        return {"__array__": encode(value.tolist(), where), "dtype": value.dtype.str}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        cls = type(value)
        if not cls.__module__.startswith("vmc."):
            raise MapFileError(f"cannot save {where}: {cls.__qualname__} is not a vmc type")
        fields = {f.name: encode(getattr(value, f.name), f"{where}.{f.name}")
                  for f in dataclasses.fields(value) if f.init}
        return {"__dataclass__": f"{cls.__module__}:{cls.__qualname__}", "fields": fields}
    raise MapFileError(f"cannot save {where}: {type(value).__name__} values are not supported")


def decode(data):
    """The inverse of `encode`; only vmc dataclasses are built (no other code runs)."""
    import importlib

    if isinstance(data, list):
        return [decode(v) for v in data]
    if not isinstance(data, dict):
        return data
    if "__tuple__" in data:
        return tuple(decode(v) for v in data["__tuple__"])
    if "__dict__" in data:
        return {k: decode(v) for k, v in data["__dict__"].items()}
    if "__array__" in data:
        return np.array(decode(data["__array__"]), dtype=np.dtype(data["dtype"]))
    if "__generator__" in data:
        return _generator(data["__generator__"])
    if "__dataclass__" in data:
        module, _, name = str(data["__dataclass__"]).partition(":")
        if not module.startswith("vmc.") or not name.isidentifier():
            raise ValueError(f"type {data['__dataclass__']!r} is not a vmc type")
        cls = getattr(importlib.import_module(module), name, None)
        if cls is None or not dataclasses.is_dataclass(cls):
            raise ValueError(f"type {data['__dataclass__']!r} does not exist in this vmc")
        return cls(**{k: decode(v) for k, v in data["fields"].items()})
    raise ValueError(f"unexpected value {sorted(data)[:3]}")


def _remove(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def _text(data) -> str:
    return data.decode("utf-8") if isinstance(data, bytes) else str(data)


# --- loading -----------------------------------------------------------------------------------


def read_map(path: str | os.PathLike, data: bytes | None = None) -> tuple[dict, str, dict[str, np.ndarray]]:
    """Read and check a map file: (header, URDF text, arrays). Raises MapFileError.

    With `data` (what `map_bytes` returns), that is read instead of the file; `path` names it.
    """
    path = Path(path)
    if data is not None:
        raw = bytes(data)
    elif not path.is_file():
        raise MapFileError(f"map file not found: {path}")
    else:
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise MapFileError(f"cannot read map file {path}: {exc.strerror or exc}") from None
    if not raw:
        raise MapFileError(f"{path} is empty (not a vmc map)")
    if not raw.startswith(b"PK"):
        raise MapFileError(f"{path} is not a vmc map (not an .npz archive)")
    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as archive:
            names = set(archive.files)
            if "header" not in names:
                raise MapFileError(f"{path} is not a vmc map (an .npz file without a vmc header)")
            arrays = {name: archive[name] for name in archive.files}  # reads and CRC-checks all
    except MapFileError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as exc:
        detail = _first_line(exc)
        raise MapFileError(f"{path} is truncated or corrupted ({detail})") from None
    try:
        header = json.loads(str(arrays.pop("header")))
    except (ValueError, TypeError):
        raise MapFileError(f"{path} is corrupted (its header is not valid JSON)") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise MapFileError(f"{path} is not a vmc map (header format {header.get('format') if isinstance(header, dict) else None!r})")
    version = header.get("version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise MapFileError(f"{path} is corrupted (format version {version!r})")
    if version > FORMAT_VERSION:
        raise MapFileError(f"{path} was written by a newer vmc (map format {version}; this one reads up to "
                           f"{FORMAT_VERSION}): upgrade vmc")
    if version < 1:
        raise MapFileError(f"{path} is corrupted (format version {version})")
    missing = [k for k in ("config", "t", "train_rngs", "eval_rngs", "ee_link") if k not in header]
    missing += [f"arm/{n}" for n in _ARM_ARRAYS if f"arm/{n}" not in arrays]
    missing += [f"state/{n}" for n in CORE_STATE if f"state/{n}" not in arrays]
    missing += ["urdf"] if "urdf" not in arrays else []
    if missing:
        raise MapFileError(f"{path} is incomplete (missing {', '.join(missing)})")
    urdf = str(arrays.pop("urdf"))
    return header, urdf, arrays


def map_networks(path: str | os.PathLike) -> int:
    """How many networks (one per seed) the map at `path` holds, from its header alone (cheap: the
    arrays are not read). For a map `load_learner` has just read; MapFileError if the header is bad."""
    try:
        with np.load(path, allow_pickle=False) as archive:
            header = json.loads(str(archive["header"]))
        return len(header["train_rngs"])
    except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile) as exc:
        raise MapFileError(f"{path}: cannot read its header ({_first_line(exc)})") from None


def load_learner(path: str | os.PathLike, data: bytes | None = None, *, allow_nonfinite: bool = False,
                 network: int | None = None) -> Learner:
    """A new Learner, exactly as saved (state, step count, generators, arm extension, cameras).

    `network`: keep only that network of a map of several (one per seed): a learner of one
    network that goes on exactly as that network would have in the whole (with ideal cameras;
    noisy sensors draw from one generator for all networks, so their noise then differs).

    Raises MapFileError (one line) if the file is missing, truncated, corrupted, foreign, from a
    newer vmc, or inconsistent; nothing outside the new learner is changed in any case. With
    `data` (from `map_bytes`), the map is read from memory and `path` only names it in messages;
    `allow_nonfinite` accepts NaN or inf in a network not marked diverged (a copy of a learner
    that is about to find out, as the app's learner process receives it).
    """
    path = Path(path)
    header, urdf_text, arrays = read_map(path, data)
    try:
        config = decode(header["config"])
        cameras = decode(header["cameras"]) if header.get("cameras") is not None else config.cameras
        values = {k: decode(v) for k, v in dict(header.get("values") or {}).items()}
        train_rngs = [_generator(s) for s in header["train_rngs"]]
        eval_rngs = [_generator(s) for s in header["eval_rngs"]]
        sensor_rng = _generator(header["sensor_rng"]) if header.get("sensor_rng") is not None else None
    except (ConfigError, RobotModelError) as exc:
        raise MapFileError(f"{path}: the saved configuration is refused: {_first_line(exc)}") from None
    except (TypeError, ValueError, KeyError, AttributeError, ImportError) as exc:
        raise MapFileError(f"{path} is corrupted (its header does not decode: {_first_line(exc)})") from None
    if not isinstance(config, Config):
        raise MapFileError(f"{path} is corrupted (its configuration is a {type(config).__name__})")
    try:
        arm = _arm_from_text(urdf_text, header["ee_link"], header.get("urdf_source"))
    except RobotModelError as exc:
        raise MapFileError(f"{path}: {_first_line(exc)}") from None
    # The saved arrays, not the URDF text's decimal rounding, define the arm the map learned.
    saved_arm = {}
    for name in _ARM_ARRAYS:
        saved, current = arrays.pop(f"arm/{name}"), np.asarray(getattr(arm, name))
        if saved.shape != current.shape or saved.dtype != current.dtype:
            raise MapFileError(f"{path} is corrupted (arm array {name!r} is {saved.dtype}{list(saved.shape)}, "
                               f"the saved URDF gives {current.dtype}{list(current.shape)})")
        saved_arm[name] = saved
    arm = dataclasses.replace(arm, **saved_arm)
    state = {name[len("state/"):]: value for name, value in arrays.items() if name.startswith("state/")}
    t = header["t"]
    if not isinstance(t, int) or isinstance(t, bool) or t < 0:
        raise MapFileError(f"{path} is corrupted (step count {t!r})")
    K, N, L = len(config.seeds), config.n_nodes, arm.n_joints
    if not (len(train_rngs) == len(eval_rngs) == K):
        raise MapFileError(f"{path} is corrupted (needs {K} generator states of each kind)")
    expected = {"w": (K, N, 4), "theta": (K, N, L), "A": (K, N, L, 4), "metric": (K, 4),
                "guard_count": (K,), "unseen_count": (K,), "diverged_at": (K,)}
    for name, shape in expected.items():
        value = state[name]
        if value.shape != shape or value.dtype.kind not in "fiu":
            raise MapFileError(f"{path} is corrupted ({name} is {value.dtype}{list(value.shape)}, "
                               f"expected {list(shape)} numbers)")
    if network is not None:
        if isinstance(network, bool) or not isinstance(network, (int, np.integer)) or not 0 <= network < K:
            raise MapFileError(f"{path} holds {K} network{'s' if K != 1 else ''} (0..{K - 1}); there is no network {network!r}")
        network = int(network)
        config = config.replace(seeds=(config.seeds[network],))
        train_rngs, eval_rngs = [train_rngs[network]], [eval_rngs[network]]
    healthy = state["diverged_at"] < 0
    for name in ("w", "theta", "A", "metric"):
        if not allow_nonfinite and not np.all(np.isfinite(state[name][healthy])):
            raise MapFileError(f"{path} is corrupted ({name} holds NaN or inf)")

    if not isinstance(cameras, StereoPair):
        raise MapFileError(f"{path} is corrupted (its cameras are a {type(cameras).__name__})")
    world = World(arm, config.cameras, config.workspace)
    if getattr(config, "sensors", None) is not None:  # as World.from_config builds them
        from .sensors import SensorArray

        world.sensors = SensorArray.fit(config.sensors, config.cameras, config.workspace, list(config.seeds))
    try:
        learner = Learner(config, world=world)
    except (ConfigError, RobotModelError, ValueError) as exc:
        raise MapFileError(f"{path}: cannot rebuild the learner: {_first_line(exc)}") from None

    # Check every saved item against the fresh learner before changing anything.
    fresh_arrays, fresh_values = learner_state(learner)
    if network is not None:
        state, values = _one_network(state, values, fresh_arrays, fresh_values, K, network)
    unknown = sorted(set(state) - set(fresh_arrays) - set(fresh_values)
                     | set(values) - set(fresh_values) - set(fresh_arrays))
    unknown = [n for n in unknown if not _settable(learner, n)]
    if unknown:
        raise MapFileError(f"{path} holds state this vmc does not know ({', '.join(unknown)}); upgrade vmc")
    missing = sorted(n for n in fresh_arrays if n not in state and not n.startswith(_LATER_STATE))
    if missing:
        raise MapFileError(f"{path} lacks state this vmc needs ({', '.join(missing)}); it cannot be resumed")
    for name, value in state.items():
        current = fresh_arrays.get(name)
        if current is not None and (current.shape != value.shape or current.dtype != value.dtype):
            raise MapFileError(f"{path} is corrupted (state {name!r} is {value.dtype}{list(value.shape)}, "
                               f"this learner has {current.dtype}{list(current.shape)})")
    extension = header.get("extension")
    if extension is not None and not (isinstance(extension, (int, float)) and np.isfinite(extension)):
        raise MapFileError(f"{path} is corrupted (arm extension {extension!r})")

    # All checked: fill the new learner.
    for name, value in list(state.items()) + list(values.items()):
        if isinstance(value, np.ndarray):
            value = np.array(value, copy=True)
        owner, _, attr = name.rpartition(".")
        setattr(getattr(learner, owner) if owner else learner, attr, value)
    learner.t = t
    learner.train_rngs, learner.eval_rngs = train_rngs, eval_rngs
    learner.last = None
    if cameras != config.cameras:  # moved while learning (World.shift_camera)
        learner.world.cameras = cameras
    if sensor_rng is not None and getattr(learner.world, "sensors", None) is not None:
        learner.world.sensors.rng = sensor_rng
    if extension is not None:
        try:
            learner.world.extend_last_segment(float(extension))
        except (TypeError, ValueError) as exc:
            raise MapFileError(f"{path} is corrupted (arm extension {extension!r}: {_first_line(exc)})") from None
    return learner


def _one_network(state: dict, values: dict, fresh_arrays: dict, fresh_values: dict, K: int, k: int):
    """The saved state of network k alone, shaped like a fresh one-network learner's.

    Arrays with the network axis first (K, ...) are cut to (1, ...); lists with one entry per
    network (e.g. generators of a helper) to [entry k]; a list of alarms (network, step) keeps
    network k's, renumbered 0; a helper's network count becomes 1.
    """
    state = dict(state)
    for name, value in state.items():
        fresh = fresh_arrays.get(name)
        if fresh is not None and value.ndim and value.shape[0] == K and fresh.shape == (1,) + value.shape[1:]:
            state[name] = value[k:k + 1]
    values = dict(values)
    for name, value in values.items():
        fresh = fresh_values.get(name)
        if name.endswith(".alarms") and isinstance(value, list):
            values[name] = [(0, step) for j, step in value if j == k]
        elif name.endswith(".K") and value == K:
            values[name] = 1
        elif isinstance(value, list) and len(value) == K and isinstance(fresh, list) and len(fresh) == 1:
            values[name] = [value[k]]
    return state, values


def _settable(learner: Learner, name: str) -> bool:
    """True if `name` ("attr" or "helper.attr") is an attribute of the fresh learner."""
    owner, _, attr = name.rpartition(".")
    target = getattr(learner, owner, None) if owner else learner
    return target is not None and hasattr(target, attr)


def _generator(state: dict) -> np.random.Generator:
    bit_generator = getattr(np.random, state["bit_generator"])()
    bit_generator.state = state
    return np.random.Generator(bit_generator)


def _arm_from_text(text: str, ee_link: str, source: str | None) -> ArmModel:
    """The arm from the saved URDF text (meshes resolved next to the original file if it is there)."""
    import yourdfpy

    mesh_dir = ""
    if source and Path(source).suffix.lower() == ".urdf" and Path(source).is_file():
        mesh_dir = str(Path(source).resolve().parent)
    try:
        urdf = yourdfpy.URDF.load(io.BytesIO(text.encode("utf-8")), build_scene_graph=True,
                                  load_meshes=False, mesh_dir=mesh_dir)
    except Exception as exc:  # lxml and friends: say it is the saved URDF that is bad
        raise RobotModelError(f"the saved URDF is malformed ({_first_line(exc)})") from None
    return ArmModel.from_urdf(urdf, ee_link)
