"""A sweep's runs: each point of a SPEC as a checked Config, each run's key, and runs trained and measured.

`PointResolver` turns a point's values into a `Point`: its Config (every value checked as a
configuration file's; a bad one is a `SpecError` naming the field and the point), its `Change`
and a digest of everything that decides its results. A run is a point with one seed; its key is
`<digest>/<seed>`, so a finished run is known by what it is, not by where it stood in the SPEC: a
grown SPEC (more samples, more seeds) reuses every run it shares with the old one.

`Unit` is what one learner trains: some seeds of one point, together (in lockstep, cheaper than one
by one): each network is exactly what it would be alone, whatever the variant (every random draw is
the network's own: tests/test_determinism.py, tests/test_sweep.py). `run_unit` measures every run of a unit into one
row of outcomes each (the columns of `measure_columns`); a run that diverges or raises is a row
with its status and reason, never a lost sweep.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import math
import os

import numpy as np

from ..core.checks import ConfigError, first_line
from ..io.config_file import check_config, config_from_dict, config_to_dict
from ..model.config import Config
from ..world import gallery
from ..world.robot import ArmModel, RobotModelError
from ..world.urdf import ROBOTS_DIR, robot_path
from ..world.scene import auto_scene
from .curves import ERROR_NAMES, Curve
from .sweep_spec import Measures, SpecError, SpecFields, SweepSpec, merge
from .variants import CHANGE_KINDS, Change, movements_to, parse_variant, recovery, run_variant

DEFAULT_SHIFT = (0.02, 0.0, 0.01, 1.0, 0.5)  # `vmc compare --change shift`'s default move of the camera
STATUSES = ("ok", "diverged", "error")


@dataclasses.dataclass(frozen=True)
class Protocol:
    """What every run of a sweep does: its steps, evaluations and measures."""

    steps: int
    eval_every: int
    eval_targets: int
    measures: Measures

    @classmethod
    def of(cls, spec: SweepSpec) -> "Protocol":
        return cls(spec.steps, spec.eval_every, spec.eval_targets, spec.measures)

    def evaluations(self, change: Change) -> tuple[int, ...]:
        """Evaluations besides the regular ones: the asked steps, and the recovery window's end."""
        extra = set(self.measures.errors_at)
        if change.kind != "none" and change.at + self.measures.window <= self.steps:
            extra.add(change.at + self.measures.window)
        return tuple(sorted(extra))


@dataclasses.dataclass(frozen=True)
class Point:
    """One point of the sweep: its varied values, its Config (seeds (0,)) and change, and `failure`,
    why its runs cannot start ("" if they can: the scene does not suit the arm, say)."""

    index: int
    values: dict
    config: Config | None
    change: Change
    digest: str
    failure: str = ""

    def key(self, seed: int) -> str:
        return f"{self.digest}/{seed}"


def label(values: dict) -> str:
    """A point's values as `field=value, ...`."""
    return ", ".join(f"{k}={json.dumps(v) if not isinstance(v, str) else v}" for k, v in values.items())


class PointResolver:
    """Points to `Point`s, with the arm-dependent parts (the automatic scene, the scene check) done
    once per arm and scene."""

    def __init__(self, spec: SweepSpec):
        self.spec = spec
        self.protocol = Protocol.of(spec)
        self.f = SpecFields(spec.source)
        self._scenes: dict = {}
        self._checked: dict = {}

    def resolve(self, index: int, values: dict) -> Point:
        spec = self.spec
        data, robot, variant, change = copy.deepcopy(spec.base), spec.robot, spec.variant, dict(spec.change)
        try:
            for field, value in values.items():
                if field == "robot":
                    robot = value
                elif field == "variant":
                    variant = value
                elif field.startswith("change."):
                    change[field[len("change."):]] = value
                else:
                    _set(data, field, value)
            config, auto = self._config(data, robot, variant)
            change = self._change(change, config)
        except (ConfigError, RobotModelError, ValueError) as exc:
            where = f" (point {index}: {label(values)})" if values else ""
            message = first_line(exc)
            if not message.startswith(spec.source):
                message = f"{spec.source}: {message}"
            raise SpecError(message + where) from None
        failure = ""
        try:
            if auto:
                config = self._auto_scene(config, data.get("scene", {}))
            self._check(config, auto and "workspace" not in data.get("scene", {}))
        except (ConfigError, RobotModelError) as exc:
            failure = first_line(exc)
        return Point(index, dict(values), config, change, self._digest(config, change), failure)

    def points(self) -> list[Point]:
        """Every point of the SPEC; a SpecError if none of them can run (the SPEC's fault, then)."""
        points = [self.resolve(i, values) for i, values in enumerate(self.spec.points)]
        if points and all(p.failure for p in points):
            reason = points[0].failure.removeprefix(f"{self.spec.source}: ")
            raise SpecError(f"{self.spec.source}: no point can run: {reason}")
        return points

    def _config(self, data: dict, robot, variant) -> tuple[Config, bool]:
        f = self.f
        scene = data.get("scene", {})
        auto = robot is not None
        if isinstance(scene, dict) and "auto" in scene:
            auto = f.flag("scene.auto", scene.pop("auto"))
        if robot is not None:
            entry = gallery.robot(f.text("robot", robot))
            arm = data.setdefault("arm", {})
            f.table("arm", arm, {"urdf", "ee_link", "extension"})
            if "urdf" in arm:
                f.fail("robot", f"and arm.urdf name two arms ({robot}, {arm['urdf']}); give one")
            arm["urdf"] = str(entry.path)
            arm.setdefault("ee_link", entry.ee_link)
        source, base_dir = self.spec.source, self.spec.base_dir
        config = config_from_dict(copy.deepcopy(data), source=source, base_dir=base_dir, check_scene=False)
        if variant is not None:  # the variant, then what the SPEC gives on top ("book" with init.a_range = 1e6)
            try:
                config = parse_variant(f.text("variant", variant), config)[1]
            except ValueError as exc:
                f.fail("variant", f"{variant!r}: {first_line(exc)}")
            merged = merge(config_to_dict(config), copy.deepcopy(data))
            config = config_from_dict(merged, source=source, base_dir=base_dir, check_scene=False)
        return config, auto

    def _auto_scene(self, config: Config, scene: dict) -> Config:
        """The automatic scene of the config's arm (what the SPEC's [scene] gives stays)."""
        key = (config.arm, config.ee_link, config.n_nodes)
        if key not in self._scenes:
            arm = ArmModel.from_urdf(config.arm, config.ee_link)
            self._scenes[key] = auto_scene(arm, n_nodes=config.n_nodes)
        workspace, cameras = self._scenes[key]
        given = [f"camera{i}" in scene for i in (1, 2)]
        cameras = type(cameras)(tuple(mine if keep else auto for keep, mine, auto in
                                      zip(given, config.cameras.cameras, cameras.cameras)))
        return config.replace(workspace=config.workspace if "workspace" in scene else workspace, cameras=cameras)

    def _check(self, config: Config, derived_box: bool) -> None:
        key = repr((config.arm, config.ee_link, config.extension, config.workspace, config.cameras, config.init,
                    config.n_nodes, derived_box))
        if key not in self._checked:
            try:
                check_config(config, self.spec.source, reach=not derived_box)
                self._checked[key] = None
            except (ConfigError, RobotModelError) as exc:
                self._checked[key] = exc
        if self._checked[key] is not None:
            raise self._checked[key]

    def _change(self, table: dict, config: Config) -> Change:
        f = self.f
        kind = f.text("change.kind", table.get("kind", "extend" if table else "none"), CHANGE_KINDS)
        if kind == "none":
            return Change("none", 0)
        if "at" not in table:
            f.fail("change.at", f"is missing (the step of the change, 1..{self.spec.steps})")
        at = f.number("change.at", table["at"], low=1, high=self.spec.steps, integer=True)
        camera = f.number("change.camera", table.get("camera", 2), low=1, high=2, integer=True)
        size = f.number("change.size", table.get("size", 1.0), low=0, low_open=True, high=1e3)
        shift = tuple(size * x for x in f.vector("change.shift", table.get("shift", list(DEFAULT_SHIFT)), 5))
        extension = f.number("change.extension", table["extension"], low=-1e3, high=1e3) \
            if "extension" in table else config.extension
        return Change(kind, at, camera=camera, shift=shift, extension=size * extension)

    def _digest(self, config: Config, change: Change) -> str:
        """What decides a run's results besides its seed: the config, the change, the protocol.

        An arm given by its file (a gallery robot, --urdf) counts by the file's bytes, not its path:
        the same sweep has the same keys wherever vmc and the robots are installed."""
        data = config_to_dict(config)
        data["arm"]["urdf"] = _arm_identity(config.arm)
        text = json.dumps({"config": data, "change": dataclasses.asdict(change),
                           "protocol": dataclasses.asdict(self.protocol)}, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:24]


def _arm_identity(arm) -> str:
    """A bundled arm's name as it is; an arm's URDF file by a digest of its contents."""
    text = str(arm)
    if (ROBOTS_DIR / f"{text}.urdf").is_file() and os.sep not in text:
        return text
    return "sha256:" + hashlib.sha256(robot_path(arm).read_bytes()).hexdigest()


def _set(data: dict, field: str, value) -> None:
    """data[a][b][c] = value for the field "a.b.c" (tables made where missing)."""
    *tables, key = field.split(".")
    for name in tables:
        data = data.setdefault(name, {})
        if not isinstance(data, dict):
            raise SpecError(f"{field} is set inside a value that is not a table")
    data[key] = value


@dataclasses.dataclass(frozen=True)
class Unit:
    """Runs one learner trains: the seeds of `config` (all of one point), each run's key."""

    uid: int
    point: int
    config: Config
    change: Change
    protocol: Protocol
    keys: tuple[str, ...]

    def alone(self) -> list["Unit"]:
        """This unit's runs, one unit each."""
        return [dataclasses.replace(self, config=self.config.with_seeds([s]), keys=(k,))
                for s, k in zip(self.config.seeds, self.keys)]


def make_units(points: list[Point], seeds: tuple[int, ...], done: set[str], protocol: Protocol,
               lockstep: int = 8) -> list[Unit]:
    """The units of the runs not `done`: seeds of a point in lockstep groups of up to `lockstep`.
    Which runs share a learner never changes a result."""
    units = []
    for p in points:
        if p.failure:
            continue
        todo = [s for s in seeds if p.key(s) not in done]
        size = max(1, lockstep)
        for i in range(0, len(todo), size):
            group = todo[i:i + size]
            units.append(Unit(len(units), p.index, p.config.with_seeds(group), p.change, protocol,
                              tuple(p.key(s) for s in group)))
    return units


def measure_columns(protocol: Protocol, change: bool) -> list[tuple[str, str]]:
    """(name, type) of every outcome column: "str", "int" or "float" (NaN where not measured)."""
    m = protocol.measures
    cols = [("status", "str"), ("reason", "str"), ("diverged_at", "int"), ("workspace_length", "float")]
    cols += [(f"error_{n}_final", "float") for n in ERROR_NAMES]
    cols += [("error_final_pct", "float")]  # after `correction` corrections, in % of the work space's length
    cols += [(f"error_{n}_t{t}", "float") for t in m.errors_at for n in ERROR_NAMES]
    cols += [(movements_column(level), "float") for level in m.movements_to]
    if change:
        cols += [("error_before_change", "float"), ("error_after_change", "float"),
                 (f"error_change_plus_{m.window}", "float"), ("steps_to_recover", "float")]
    return cols


def movements_column(level: float) -> str:
    return f"movements_to_{level:g}pct"


def failed_row(key: str, seed: int, status: str, reason: str, protocol: Protocol, change: bool) -> dict:
    """The outcome row of a run that measured nothing."""
    row = {name: (math.nan if kind == "float" else -1 if kind == "int" else "")
           for name, kind in measure_columns(protocol, change)}
    row.update(key=key, seed=int(seed), status=status, reason=reason)
    return row


def run_unit(unit: Unit) -> list[dict]:
    """Train and measure a unit's runs: one outcome row per run (key, seed, measure_columns)."""
    p, m, change = unit.protocol, unit.protocol.measures, unit.change
    try:
        result = run_variant(unit.config, p.steps, change, p.eval_every, m.dense_every, m.dense_span, p.eval_targets,
                             evaluations=p.evaluations(change))
    except Exception as exc:  # a run that raises is a row with its reason
        if len(unit.keys) > 1:  # which seed raised: each alone, as it would run unbatched
            return [row for single in unit.alone() for row in run_unit(single)]
        return [failed_row(unit.keys[0], unit.config.seeds[0], "error", f"{type(exc).__name__}: {first_line(exc)}",
                           p, change.kind != "none")]
    return [outcome(result.curve, k, key, p, change) for k, key in enumerate(unit.keys)]


def outcome(curve: Curve, k: int, key: str, protocol: Protocol, change: Change) -> dict:
    """Network k's row: status, final errors, errors at the asked steps, movements, recovery."""
    m = protocol.measures
    seed = curve.seeds[k]
    diverged_at = None if curve.diverged_at is None else (curve.diverged_at[k],)
    one = Curve(curve.step, curve.extended, curve.errors[:, k:k + 1], (seed,), curve.extend_at, 0.0, diverged_at,
                curve.workspace_length)
    diverged = one.diverged()
    row = {"key": key, "seed": int(seed), "status": "diverged" if diverged else "ok",
           "reason": one.divergence() or "", "diverged_at": int(diverged.get(seed, -1))}
    row.update({f"error_{n}_final": float(e) for n, e in zip(ERROR_NAMES, one.errors[-1, 0])})
    row["workspace_length"] = float(curve.workspace_length)
    row["error_final_pct"] = float(100 * one.errors[-1, 0, m.correction] / curve.workspace_length)
    for t in m.errors_at:
        e = one.at(t, extended=False if change.kind != "none" and t == change.at else None)
        row.update({f"error_{n}_t{t}": float(x) for n, x in zip(ERROR_NAMES, e[0] if e is not None else [np.nan] * 3)})
    for level in m.movements_to:
        row[movements_column(level)] = float(movements_to(one, level / 100, m.correction)[0])
    if change.kind != "none":
        rec = recovery(one, m.correction, m.tolerance, m.window)
        row.update(error_before_change=float(rec.before[0]), error_after_change=float(rec.after[0]),
                   steps_to_recover=float(rec.steps[0]) if rec.steps[0] >= 0 else math.nan)
        row[f"error_change_plus_{m.window}"] = float(rec.at_window[0])
    return row
