"""Saved maps: a trained learner in one `.npz` file, and back, bit for bit.

A map file is an uncompressed NumPy `.npz` archive (a zip file, every member CRC-checked) with:

- `header`: a JSON text with the format name ("vmc-map") and version, the configuration (every
  field of the `Config` dataclasses, see `encode`), the step count, the arm extension, the camera
  poses, the random generators' states (`bit_generator.state`) and where the URDF came from;
- `urdf`: the URDF text of the unextended arm, so a map loads without the original file;
- `arm/...`: the arm's chain arrays, so the loaded arm moves exactly as the saved one did;
- `state/...`: every array of the learner's state (w, theta, A, metric, guard_count, ...).

Saving writes to a temporary file in the same folder and renames it over the target
(`os.replace`), so a crash mid-save leaves the old file intact; temporaries a killed save left
are swept at the next save of that name. Loading reads the file with a strict parser of this
format (`MapArchive`: the zip directory, each `.npy` header matched by a fixed pattern, never
evaluated; declared sizes checked against the file and capped before anything is unpacked;
the JSON header's size and nesting limited), checks everything before building the new learner
and raises `MapFileError` (one line naming the file) for a missing, truncated, corrupted,
hostile, foreign or newer-version file; it never touches an existing learner.

The app calls `safe_map_path(folder, name)` on every name a browser sends: only plain file names
are accepted, so nothing can be read or written outside the maps folder.
"""

from __future__ import annotations

import dataclasses
import glob
import io
import json
import math
import os
import re
import shutil
import stat
import struct
import tempfile
import time
import zipfile
import zlib
from pathlib import Path

import numpy as np

from ..core import limits
from ..world.cameras import StereoPair
from ..core.checks import first_line as _first_line
from ..model import guards
from ..model.config import Config, ConfigError
from ..model.learner import Learner
from ..world.robot import ArmModel, RobotModelError, robot_path
from ..world.world import World

FORMAT = "vmc-map"
FORMAT_VERSION = 1
SUFFIX = ".npz"

# The learner's state: arrays with a leading network axis K, the step count and the generators.
CORE_STATE = ("w", "theta", "A", "metric", "guard_count", "unseen_count", "diverged_at")
# Learner attributes that are not state: rebuilt from the configuration, or saved on their own.
_NOT_STATE = {"config", "world", "last", "train_rngs", "eval_rngs", "coords", "_k", "_d2", "K", "N", "L",
              "_rates", "_scales"}  # (the last two: scratch the rule fills before each use, np.empty until then)
# State added after map format 1 began: a map without it starts from the fresh learner's value.
# (The catch-up ring of fast re-learning: the last steps before an alarm, empty in an older map;
# rapid learning's self-model and replayed targets, which a map saved before them starts afresh.)
_LATER_STATE = ("relearn.past_", "rapid.", "pose", "redrawn_count")  # (and where each arm stands, targets redrawn)
# State and configuration fields of earlier versions that this one no longer has. A map with the
# tensor-form self-model of rapid learning (issue 15; replaced by the chain of issue 25) loads with
# its rapid state started afresh (what the moves showed is re-learnt in a few dozen steps).
_OBSOLETE_STATE = ("rapid.gram", "rapid.model", "rapid.replay_rng")
_DROPPED_FIELDS = {"vmc.beyond.rapid:RapidConfig": ("model_decay", "model_max_features", "model_every",
                                                    "model_fast_steps")}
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
    if not _NAME_RE.match(name) or name != name.strip() or ".." in name or name.endswith("."):
        raise MapFileError(
            f"map name {shown!r} is not a plain file name (letters, digits, '.', '_', '-', spaces; "
            f"no paths, no leading or trailing dot)")
    if name.lower().endswith(SUFFIX):  # "UPPER.NPZ" is saved, listed and loaded as "UPPER.npz"
        name = name[:-len(SUFFIX)] + SUFFIX
    else:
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
    return {
        "arrays": {name: np.array(value, copy=True) for name, value in arrays.items()},
        "values": values,
        "t": int(learner.t),
        "train_rngs": [g.bit_generator.state for g in learner.train_rngs],
        "eval_rngs": [g.bit_generator.state for g in learner.eval_rngs],
        "sensor_rngs": sensor_states(world),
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
    sensors = getattr(world, "sensors", None)
    if state["sensor_rngs"] is not None and sensors is not None:
        for generators, states in zip((sensors.rngs, sensors.measure_rngs), state["sensor_rngs"], strict=True):
            for g, s in zip(generators, states, strict=True):
                g.bit_generator.state = s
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


def sensor_states(world) -> list[list[dict]] | None:
    """The states of the sensors' noise generators, [learning, measuring] with one per network
    each (None for ideal cameras)."""
    sensors = getattr(world, "sensors", None)
    if sensors is None:
        return None
    return [[g.bit_generator.state for g in generators] for generators in (sensors.rngs, sensors.measure_rngs)]


def map_bytes(learner: Learner, *, allow_diverged: bool = False) -> bytes:
    """The map file's content for `learner` (what `save_learner` writes)."""
    if not allow_diverged:
        problem = implausible_state(vars(learner), learner.config, learner.world.cameras)
        if learner.diverged.any():
            idx = np.flatnonzero(learner.diverged)
            where = ", ".join(f"seed {learner.config.seeds[i]} at step {learner.diverged_at[i]}" for i in idx)
        elif problem is not None:  # diverged past the guard (e.g. found by an evaluation): never saved either
            where = f"seed {learner.config.seeds[problem[0]]} at step {learner.t}: its {problem[1]}"
        if learner.diverged.any() or problem is not None:
            raise MapFileError(f"not saving: learning diverged ({where}); Reset, or save with allow_diverged")
    world = learner.world
    base = getattr(world, "base_body", world.base_arm)  # rendered cameras: the URDF's arm, not the marker's chain
    arrays, values = learner_state(learner)
    header = {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "config": encode(learner.config, where="config"),
        "t": int(learner.t),
        "extension": float(world.arm.extension - base.extension) if world.extended else None,
        "cameras": encode(world.cameras, where="cameras"),
        "sensor_rngs": sensor_states(world),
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
    sweep_temporaries(path)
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


def check_writable(folder: str | os.PathLike, need: int, what: str) -> None:
    """Raise MapFileError unless `folder` takes a new file and has `need` bytes free (checked by
    writing and removing a probe file, so read-only mounts and permissions are both seen)."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".vmc-probe.", suffix=".tmp", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise MapFileError(f"{what}: cannot write in {folder}: {exc.strerror or exc}") from None
    free = shutil.disk_usage(folder).free
    if free < need:
        raise MapFileError(f"{what}: {folder} has {limits.size_text(free)} free, {limits.size_text(need)} are needed")


def sweep_temporaries(path: Path, older_than: float = 60.0) -> list[Path]:
    """Remove `.NAME.*.tmp` files a killed save of `path` left next to it (older than `older_than`
    seconds, so a save under way in another process is not disturbed); returns those removed."""
    removed = []
    now = time.time()
    try:
        candidates = list(path.parent.glob(f".{glob.escape(path.name)}.*.tmp"))
    except OSError:
        return removed
    for tmp in candidates:
        try:
            if tmp.is_file() and not tmp.is_symlink() and now - tmp.stat().st_mtime > older_than:
                tmp.unlink()
                removed.append(tmp)
        except OSError:
            pass
    return removed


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


# Maps written before vmc's modules moved into subpackages name their types by the old modules.
_MOVED_MODULES = {
    "vmc.checks": "vmc.core.checks", "vmc.limits": "vmc.core.limits", "vmc.schedules": "vmc.core.schedules",
    "vmc.cameras": "vmc.world.cameras", "vmc.sensors": "vmc.world.sensors", "vmc.robot": "vmc.world.robot",
    "vmc.config": "vmc.model.config", "vmc.relearn": "vmc.beyond.relearn", "vmc.rapid": "vmc.beyond.rapid",
    "vmc.neural_gas": "vmc.beyond.neural_gas",
}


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
        module = _MOVED_MODULES.get(module, module)
        try:
            cls = getattr(importlib.import_module(module), name, None)
        except ImportError:
            cls = None
        if cls is None or not dataclasses.is_dataclass(cls):
            raise ValueError(f"type {data['__dataclass__']!r} does not exist in this vmc")
        dropped = _DROPPED_FIELDS.get(f"{module}:{name}", ())
        return cls(**{k: decode(v) for k, v in data["fields"].items() if k not in dropped})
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
    Nothing is allocated before it is checked: the zip directory and every member's `.npy` header
    are parsed first (`MapArchive`), each declared shape must account for the member's bytes
    exactly, and the learner's arrays must have the shapes the header's lattice, seeds and arm
    give; only then are the arrays read (and CRC-checked).
    """
    path = Path(path)
    archive = MapArchive(path, data)
    header = archive.header()
    archive.check_shapes(header)
    arrays = {name: archive.array(name) for name in archive.members if name != "header"}
    missing = [k for k in ("config", "t", "train_rngs", "eval_rngs", "ee_link") if k not in header]
    missing += [f"arm/{n}" for n in _ARM_ARRAYS if f"arm/{n}" not in arrays]
    missing += [f"state/{n}" for n in CORE_STATE if f"state/{n}" not in arrays]
    missing += ["urdf"] if "urdf" not in arrays else []
    if missing:
        raise MapFileError(f"{path} is incomplete (missing {', '.join(missing)})")
    urdf = arrays.pop("urdf")
    if not isinstance(urdf, str):
        raise MapFileError(f"{path} is corrupted (its URDF is not text)")
    return header, urdf, arrays


def map_networks(path: str | os.PathLike) -> int:
    """How many networks (one per seed) the map at `path` holds, from its header alone (cheap: the
    arrays are not read). For a map `load_learner` has just read; MapFileError if the header is bad."""
    header = MapArchive(Path(path)).header()
    rngs = header.get("train_rngs")
    if not isinstance(rngs, list):
        raise MapFileError(f"{path} is corrupted (its header has no generator states)")
    return len(rngs)


# --- the map reader: a strict parser of our own format -----------------------------------------

# A member's name: the header, the URDF, an arm array or a state array ("state/relearn.past_u").
_MEMBER_RE = re.compile(r"^(header|urdf|arm/[A-Za-z0-9_]{1,64}|state/[A-Za-z0-9_.]{1,128})\.npy$")
# The `.npy` header dictionary exactly as NumPy writes it (keys in this order), padded with spaces.
_NPY_RE = re.compile(r"^\{'descr': '(?P<descr>[<>|=][biufU][0-9]{1,7})', 'fortran_order': (?P<fortran>False|True), "
                     r"'shape': \((?P<shape>(?:[0-9]{1,19}, ){0,7}(?:[0-9]{1,19},?)?)\), \} *\n$")
_NPY_MAGIC = b"\x93NUMPY"
_MAX_MEMBERS = 256


class MapArchive:
    """The members of a map file, checked before anything is read: `members` maps each member name
    ("state/w", without ".npy") to (dtype, shape, fortran order, zip info, data offset).

    Only stored or deflated members, never encrypted; each declared size fits the file, the
    decompressed total is capped (a zip bomb is refused from its directory), and each `.npy`
    header is parsed by `_NPY_RE` (no Python evaluation of any text)."""

    def __init__(self, path: Path, data: bytes | None = None):
        self.path = path
        raw = _map_file_bytes(path, data)
        self.size = len(raw)
        try:
            self.zip = zipfile.ZipFile(io.BytesIO(raw))
            infos = self.zip.infolist()
        except _ZIP_ERRORS as exc:
            raise self.corrupted(exc) from None
        names = [i.filename for i in infos]
        if "header.npy" not in names:
            raise MapFileError(f"{path} is not a vmc map (an .npz file without a vmc header)")
        if len(infos) > _MAX_MEMBERS or len(set(names)) != len(names):
            raise MapFileError(f"{path} is corrupted ({len(infos)} members, {len(set(names))} distinct)")
        # A zip bomb is refused here: the decompressed sizes are declared, and deflated data never
        # grows past what is declared (zipfile stops there, and the CRC check follows).
        cap = min(64 * self.size + (1 << 20), limits.budget())
        total = sum(i.file_size for i in infos)
        if total > cap:
            raise MapFileError(f"{path} is refused: its members would unpack to {limits.size_text(total)} "
                               f"(a {limits.size_text(self.size)} map may unpack to at most {limits.size_text(cap)})")
        self.members = {}
        for info in infos:
            name = self._name(info)  # the name first: its checks come before reading any byte
            self.members[name] = self._npy_header(info)

    def corrupted(self, exc: BaseException | str) -> MapFileError:
        detail = exc if isinstance(exc, str) else _first_line(exc)
        return MapFileError(f"{self.path} is truncated or corrupted ({_shown_text(detail, 120)})")

    def _name(self, info: zipfile.ZipInfo) -> str:
        match = _MEMBER_RE.match(info.filename)
        if not match:
            raise MapFileError(f"{self.path} is not a vmc map (it holds a member {_shown_text(info.filename)!r})")
        if info.flag_bits & 0x1:
            raise MapFileError(f"{self.path} is refused (member {info.filename!r} is encrypted)")
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise self.corrupted(f"member {info.filename!r} has compression method {info.compress_type}")
        if info.compress_size > self.size or info.header_offset + info.compress_size > self.size or \
                (info.compress_type == zipfile.ZIP_STORED and info.compress_size != info.file_size):
            raise self.corrupted(f"member {info.filename!r} declares {info.file_size} bytes the file does not hold")
        return match.group(1)

    def _npy_header(self, info: zipfile.ZipInfo) -> tuple:
        """(dtype, shape, fortran, info, offset of the data) from the member's `.npy` header alone."""
        try:
            with self.zip.open(info) as f:
                head = f.read(12)
                if len(head) < 10 or head[:6] != _NPY_MAGIC or head[6] not in (1, 2, 3) or head[7] != 0:
                    raise ValueError("not an .npy array")
                if head[6] == 1:
                    start, length = 10, int.from_bytes(head[8:10], "little")
                else:
                    start, length = 12, int.from_bytes(head[8:12], "little")
                if length > 4096:
                    raise ValueError(f"an .npy header of {length} bytes")
                text = (head[start:] + f.read(length - (len(head) - start)))[:length]
        except _ZIP_ERRORS + (ValueError,) as exc:
            raise self.corrupted(f"member {info.filename!r}: {_first_line(exc)}") from None
        try:
            match = _NPY_RE.match(text.decode("utf-8" if head[6] == 3 else "latin1"))
        except UnicodeDecodeError:
            match = None
        if match is None:
            raise self.corrupted(f"member {info.filename!r} has a malformed .npy header")
        try:
            dtype = np.dtype(match["descr"])  # the pattern lets through sizes numpy has no type for ('<u3138')
        except (TypeError, ValueError):
            raise self.corrupted(f"member {info.filename!r} has a malformed .npy header") from None
        shape = tuple(int(n) for n in match["shape"].replace(" ", "").split(",") if n)
        offset = start + length
        if math.prod(shape) * dtype.itemsize != info.file_size - offset:
            raise self.corrupted(f"member {info.filename!r} declares shape {list(shape)} of {dtype}, "
                                 f"{limits.size_text(math.prod(shape) * dtype.itemsize)}, but holds "
                                 f"{limits.size_text(max(info.file_size - offset, 0))}")
        return dtype, shape, match["fortran"] == "True", info, offset

    def array(self, name: str):
        """The member's array (a str for a 0-d text member), CRC-checked."""
        dtype, shape, fortran, info, offset = self.members[name]
        try:
            data = self.zip.read(info)
        except _ZIP_ERRORS as exc:
            raise self.corrupted(exc) from None
        values = np.frombuffer(bytearray(data[offset:]), dtype=dtype)
        values = values.reshape(shape, order="F" if fortran else "C")
        if dtype.kind == "U":
            if shape != ():
                raise self.corrupted(f"member {info.filename!r} is text of shape {list(shape)}")
            return str(values[()])
        return values

    def header(self) -> dict:
        """The JSON header, size and nesting checked before it is parsed; format and version checked."""
        path = self.path
        dtype, shape, _, _, _ = self.members["header"]
        if dtype.kind != "U" or shape != ():
            raise MapFileError(f"{path} is corrupted (its header is {dtype}{list(shape)}, not text)")
        if dtype.itemsize // 4 > limits.MAP_HEADER_CHARS:
            raise MapFileError(f"{path} is refused (its header is {limits.count_text(dtype.itemsize // 4)} characters "
                               f"long; at most {limits.count_text(limits.MAP_HEADER_CHARS)})")
        text = self.array("header")
        depth = _json_depth(text)
        if depth > limits.NESTING:
            raise MapFileError(f"{path} is refused (its header nests {depth} deep; at most {limits.NESTING})")
        try:
            header = json.loads(text, parse_constant=_no_constant)
        except (ValueError, TypeError, RecursionError):
            raise MapFileError(f"{path} is corrupted (its header is not valid JSON)") from None
        if not isinstance(header, dict) or header.get("format") != FORMAT:
            shown = _shown_text(repr(header.get("format") if isinstance(header, dict) else None))
            raise MapFileError(f"{path} is not a vmc map (header format {shown})")
        version = header.get("version")
        if not isinstance(version, int) or isinstance(version, bool):
            raise MapFileError(f"{path} is corrupted (format version {_shown_text(repr(version))})")
        if version > FORMAT_VERSION:
            raise MapFileError(f"{path} was written by a newer vmc (map format {_shown_text(str(version))}; "
                               f"this one reads up to {FORMAT_VERSION}): upgrade vmc")
        if version < 1:
            raise MapFileError(f"{path} is corrupted (format version {_shown_text(str(version))})")
        return header

    def check_shapes(self, header: dict) -> None:
        """The learner's arrays must have the shapes the header gives (K seeds, N nodes, L joints):
        checked from the declared shapes, before any is read."""
        K, N = _declared_size(header)
        axes = self.members.get("arm/axes")
        if K is None or N is None or axes is None or len(axes[1]) != 2:
            return  # the full checks in load_learner say what is wrong
        L = axes[1][0]
        expected = {"state/w": (K, N, 4), "state/theta": (K, N, L), "state/A": (K, N, L, 4),
                    "state/metric": (K, 4)}
        for name, shape in expected.items():
            member = self.members.get(name)
            if member is not None and member[1] != shape:
                raise MapFileError(f"{self.path} is corrupted ({name[6:]} is {member[0]}{list(member[1])}, "
                                   f"expected {list(shape)} numbers)")


_ZIP_ERRORS = (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, RuntimeError, EOFError, OSError,
               KeyError, UnicodeDecodeError, ValueError, OverflowError, struct.error, zlib.error)


def _map_file_bytes(path: Path, data: bytes | None) -> bytes:
    """The file's bytes (or `data`): a regular file of at most what memory allows."""
    if data is not None:
        raw = bytes(data)
    else:
        try:
            info = path.stat()
        except FileNotFoundError:
            raise MapFileError(f"map file not found: {path}") from None
        except OSError as exc:
            raise MapFileError(f"cannot read map file {path}: {exc.strerror or exc}") from None
        if not stat.S_ISREG(info.st_mode):
            what = "a folder" if stat.S_ISDIR(info.st_mode) else "not a regular file"
            raise MapFileError(f"map file {path} is {what}" if what == "a folder" else
                               f"map file {path} is refused ({what}: a device, FIFO or socket)")
        if info.st_size > limits.budget():
            raise MapFileError(f"map file {path} is refused: {limits.size_text(info.st_size)} does not fit the "
                               f"memory here ({limits.size_text(limits.budget())} may be used)")
        try:
            with open(path, "rb") as f:
                raw = f.read(info.st_size + 1)
        except OSError as exc:
            raise MapFileError(f"cannot read map file {path}: {exc.strerror or exc}") from None
    if not raw:
        raise MapFileError(f"{path} is empty (not a vmc map)")
    if not raw.startswith(b"PK"):
        raise MapFileError(f"{path} is not a vmc map (not an .npz archive)")
    return raw


def _json_depth(text: str) -> int:
    """The deepest nesting of [ and { in JSON text (brackets inside strings do not count)."""
    if "[" not in text and "{" not in text:
        return 0
    bare = re.sub(r'"(?:[^"\\]|\\.)*"', '""', text)
    steps = np.frombuffer(bare.encode("ascii", "replace"), dtype=np.uint8)
    change = (steps == ord("[")).astype(np.int64) + (steps == ord("{")) - (steps == ord("]")) - (steps == ord("}"))
    return int(np.cumsum(change).max(initial=0))


def _no_constant(name: str):
    raise ValueError(f"{name} is not a number a map may hold")


def _declared_size(header: dict) -> tuple[int | None, int | None]:
    """(K networks, N nodes) as the header's configuration states them, or None where it is malformed."""
    try:
        fields = header["config"]["fields"]
        seeds = fields["seeds"]["__tuple__"]
        K = len(seeds) if isinstance(seeds, list) else None
        shape = fields["lattice_shape"]["__tuple__"]
        N = math.prod(shape) if isinstance(shape, list) and len(shape) == 3 and all(
            type(n) is int and 0 < n < 1 << 20 for n in shape) else None
    except (KeyError, TypeError, AttributeError):
        return None, None
    return K, N


def _shown_text(text: str, limit: int = 60) -> str:
    """`text` cut to `limit` characters (a hostile file may hold megabytes where a name belongs)."""
    text = str(text)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def load_learner(path: str | os.PathLike, data: bytes | None = None, *, allow_nonfinite: bool = False,
                 network: int | None = None, lazy_urdf: bool = False) -> Learner:
    """A new Learner, exactly as saved (state, step count, generators, arm extension, cameras).

    `network`: keep only that network of a map of several (one per seed): a learner of one
    network that goes on exactly as that network would have in the whole (its sensors' noise
    included: each network's is its own).

    Raises MapFileError (one line) if the file is missing, truncated, corrupted, foreign, from a
    newer vmc, or inconsistent; nothing outside the new learner is changed in any case. With
    `data` (from `map_bytes`), the map is read from memory and `path` only names it in messages;
    `allow_nonfinite` accepts NaN or inf in a network not marked diverged (a copy of a learner
    that is about to find out, as the app's learner process receives it). `lazy_urdf` builds the
    arm from the saved arrays and reads yourdfpy only if the URDF model is used (vmc.world.saved_arm;
    for a command that only moves the arm, it saves most of a second).
    """
    path = Path(path)
    header, urdf_text, arrays = read_map(path, data)
    try:
        config = decode(header["config"])
        cameras = decode(header["cameras"]) if header.get("cameras") is not None else config.cameras
        values = {k: decode(v) for k, v in dict(header.get("values") or {}).items()}
        train_rngs = [_generator(s) for s in header["train_rngs"]]
        eval_rngs = [_generator(s) for s in header["eval_rngs"]]
        # (A map from before the noise was per network holds one "sensor_rng" for all its networks,
        # which cannot be split: its networks' noise starts afresh from their seeds.)
        sensor_rngs = header.get("sensor_rngs")
        if sensor_rngs is not None:
            sensor_rngs = [[_generator(s) for s in states] for states in sensor_rngs]
    except (ConfigError, RobotModelError) as exc:
        raise MapFileError(f"{path}: the saved configuration is refused: {_first_line(exc)}") from None
    except (TypeError, ValueError, KeyError, AttributeError, ImportError) as exc:
        raise MapFileError(f"{path} is corrupted (its header does not decode: {_first_line(exc)})") from None
    if not isinstance(config, Config):
        raise MapFileError(f"{path} is corrupted (its configuration is a {type(config).__name__})")
    try:
        arm = None
        if lazy_urdf:
            from ..world.saved_arm import arm_from_saved

            arm = arm_from_saved(urdf_text, header["ee_link"], {n: arrays[f"arm/{n}"] for n in _ARM_ARRAYS},
                                 _mesh_dir(header.get("urdf_source")))
        if arm is None:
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
    arm = dataclasses.replace(arm, **saved_arm, source=arm.source or _source(header.get("urdf_source")))
    state = {name[len("state/"):]: value for name, value in arrays.items() if name.startswith("state/")}
    if any(name in state or name in values for name in _OBSOLETE_STATE):
        state = {n: v for n, v in state.items() if not n.startswith("rapid.")}
        values = {n: v for n, v in values.items() if not n.startswith("rapid.")}
    t = header["t"]
    if not isinstance(t, int) or isinstance(t, bool) or t < 0:
        raise MapFileError(f"{path} is corrupted (step count {t!r})")
    K, N, L = len(config.seeds), config.n_nodes, arm.n_joints
    if not (len(train_rngs) == len(eval_rngs) == K) or sensor_rngs is not None and (
            len(sensor_rngs) != 2 or any(len(g) != K for g in sensor_rngs)):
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
        if sensor_rngs is not None:
            sensor_rngs = [[g[network]] for g in sensor_rngs]
    if not isinstance(cameras, StereoPair):
        raise MapFileError(f"{path} is corrupted (its cameras are a {type(cameras).__name__})")
    problem = None if allow_nonfinite else implausible_state(state, config, cameras)
    if problem is not None:
        raise MapFileError(f"{path} is corrupted ({problem[1]})")
    try:
        world = World.from_config(config, arm=arm)  # its sensors or rendered cameras too
        learner = Learner(config, world=world, initial=False)  # its state is filled in below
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
    if extension is not None and not (isinstance(extension, (int, float)) and not isinstance(extension, bool)
                                      and abs(extension) <= limits.EXTENSION_MAX):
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
    if sensor_rngs is not None and getattr(learner.world, "sensors", None) is not None:
        learner.world.sensors.rngs, learner.world.sensors.measure_rngs = sensor_rngs
    if extension is not None:
        try:
            learner.world.extend_last_segment(float(extension))
        except (TypeError, ValueError) as exc:
            raise MapFileError(f"{path} is corrupted (arm extension {extension!r}: {_first_line(exc)})") from None
    return learner


# w_r moves towards the images of targets (steps 6: ε h_rs <= 1), so it stays among them: a map's w
# beyond this many times the largest image coordinate of the work space is no learner's.
W_IMAGE_FACTOR = 1e6
METRIC_LIMIT = 1e100  # the camera metric's weights: ratios of image spreads, > 0


def implausible_state(state: dict, config: Config, cameras: StereoPair) -> tuple[int, str] | None:
    """The first network not marked diverged whose state no learner has, and what is wrong with
    it ("theta holds NaN or inf"); None if there is none. What no learner has: NaN or inf; θ or A
    beyond the bounds at which the learner's guard stops a network (vmc.model.guards; A may start
    larger, at the init's range, until its first step); w far outside the images of the work
    space; a metric that is not a positive weight. Such state reaches with overflowing numbers."""
    healthy = np.asarray(state["diverged_at"]) < 0
    corners = config.workspace.corners()
    with np.errstate(all="ignore"):
        extent = max(float(np.nanmax(np.abs(pair.see(corners)), initial=0.0)) for pair in (config.cameras, cameras))
    bounds = {"w": (W_IMAGE_FACTOR * extent, f"{W_IMAGE_FACTOR:g} times the work space's image"),
              "theta": (guards.THETA_LIMIT, "the learner's guard"),
              "A": (max(guards.A_LIMIT, config.init.a_scale), "the learner's guard and its init"),
              "metric": (METRIC_LIMIT, "a camera's weight")}
    for name, (bound, why) in bounds.items():
        values = np.asarray(state[name], dtype=float).reshape(len(healthy), -1)
        finite = np.isfinite(values).all(-1)
        if not finite[healthy].all():
            return int(np.flatnonzero(healthy & ~finite)[0]), f"{name} holds NaN or inf"
        largest = np.abs(values).max(-1, initial=0.0)
        if (largest[healthy] >= bound).any():
            k = int(np.flatnonzero(healthy & (largest >= bound))[0])
            return k, f"{name} holds {largest[k]:.3g}; a learner's stays within ±{bound:.3g}, {why}"
        if name == "metric" and (values.min(-1)[healthy] <= 0).any():
            k = int(np.flatnonzero(healthy & (values.min(-1) <= 0))[0])
            return k, f"metric holds {values[k].min():.3g}; a camera's weight is > 0"
    return None


def _one_network(state: dict, values: dict, fresh_arrays: dict, fresh_values: dict, K: int, k: int):
    """The saved state of network k alone, shaped like a fresh one-network learner's.

    Arrays with the network axis first (K, ...) are cut to (1, ...); lists with one entry per
    network (e.g. generators of a helper) to [entry k]; a list of alarms, restarts or cleared
    memories (network, step) keeps network k's, renumbered 0; a helper's network count becomes 1.
    """
    state = dict(state)
    for name, value in state.items():
        fresh = fresh_arrays.get(name)
        if fresh is not None and value.ndim and value.shape[0] == K and fresh.shape == (1,) + value.shape[1:]:
            state[name] = value[k:k + 1]
    values = dict(values)
    for name, value in values.items():
        fresh = fresh_values.get(name)
        if name.endswith((".alarms", ".restarts", ".cleared")) and isinstance(value, list):  # (network, step)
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


def _source(source: str | None) -> Path | None:
    """The original URDF file if it is still there (its meshes are found from it), else None."""
    try:
        return robot_path(source).resolve() if isinstance(source, str) and source else None
    except (RobotModelError, OSError):
        return None


def _mesh_dir(source: str | None) -> str:
    """The folder of the original URDF file if it is still there (its meshes), else ""."""
    if source and Path(source).suffix.lower() == ".urdf" and Path(source).is_file():
        return str(Path(source).resolve().parent)
    return ""


def _arm_from_text(text: str, ee_link: str, source: str | None) -> ArmModel:
    """The arm from the saved URDF text (meshes resolved next to the original file if it is there)."""
    import yourdfpy

    mesh_dir = _mesh_dir(source)
    try:
        urdf = yourdfpy.URDF.load(io.BytesIO(text.encode("utf-8")), build_scene_graph=True,
                                  load_meshes=False, mesh_dir=mesh_dir)
    except Exception as exc:  # lxml and friends: say it is the saved URDF that is bad
        raise RobotModelError(f"the saved URDF is malformed ({_first_line(exc)})") from None
    return ArmModel.from_urdf(urdf, ee_link)
