"""A sweep's SPEC: a TOML file naming a base configuration, the fields to vary and what to measure.

    name = "arm3 schedules"       # a title for the report (default: the file's name)
    steps = 6000                  # learning steps of every run (default 10 000)
    eval_every = 500              # steps between evaluations (default 100)
    eval_targets = 1000           # fresh targets per evaluation (default 1000)
    seeds = 8                     # seeds 0..7 for every point, or a list [0, 3, 5]

    [base]                        # what every run starts from
    config = "arm.toml"           # a vmc configuration file (docs/any-robot.md), relative to the SPEC
    robot = "ur5"                 # a gallery robot, in its automatic scene
    variant = "relearn"           # a `vmc compare` variant (default, book, relearn, rapid, gas:N, ...)
    [base.schedules]              # and any table of a configuration file
    t_max = 6000

    [change]                      # as `vmc compare`: kind = "extend" | "shift" | "none", at, camera,
    kind = "extend"               #   shift = [dx, dy, dz, yaw, pitch], extension, and size (scales
    at = 4000                     #   the shift or the extension)

    [grid]                        # every combination of these values
    "schedules.eps_out.initial" = [0.5, 0.7, 0.9]
    "schedules.sigma_out.final" = { log = [0.01, 1.0], count = 5 }    # or linear = [lo, hi]
    robot = ["ur5", "panda"]

    [[points]]                    # given points, each a table of field = value
    variant = "default"

    [sample]                      # random samples: sample i is the same for the same seed, whatever count
    count = 100
    seed = 0
    "schedules.eps_out.final" = { log_uniform = [0.01, 1.0] }    # uniform, integers = [lo, hi], choice = [...]

    [measure]
    errors_at = [1000, 3000]      # the errors at these steps besides the final one
    movements_to = [1, 0.3]       # movements until the error is <= 1 % and 0.3 % of the work space
    correction = 1                # the error the measures read: after 0, 1 or 2 corrections
    recovery = { tolerance = 1.5, window = 300 }    # after a change: steps until <= 1.5 x before

The points are every given point × every grid combination × every sample (a part left out counts
once); a field is varied in one part only. A run is one point with one seed, one row of the table.
A field is `robot`, `variant`, `change.<key>`, or a configuration file's `table.key[.key]`
(`schedules.eps.initial`, `lattice.shape`, `learning.max_theta_step`, `sensors.camera1.pixels`).
The values themselves are checked when each point becomes a configuration (vmc.experiments.sweep_runs).
Every refusal is one `SpecError` line naming the file and the field.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from pathlib import Path

import numpy as np

from ..core.checks import ConfigError
from ..io.config_file import SCHEMA, Fields, read_toml

TOP_KEYS = {"name", "steps", "eval_every", "eval_targets", "seeds", "base", "change", "grid", "points", "sample",
            "measure"}
BASE_KEYS = {"config", "robot", "variant"} | set(SCHEMA)
CHANGE_KEYS = ("kind", "at", "camera", "shift", "extension", "size")
MEASURE_KEYS = {"errors_at", "movements_to", "correction", "recovery", "plot"}
RECOVERY_KEYS = {"tolerance", "window", "dense_every", "dense_span"}
GRID_FORMS = ("linear", "log")
SAMPLE_FORMS = ("uniform", "log_uniform", "integers", "choice")
MAX_RUNS = 1_000_000  # a sweep's runs are listed in memory before the first starts
MAX_SEEDS = 1000


class SpecError(ConfigError):
    """A bad SPEC file: one line naming the file and the field."""


@dataclasses.dataclass(frozen=True)
class Measures:
    """What every run measures besides the final errors (docs/sweeps.md lists the columns)."""

    errors_at: tuple[int, ...] = ()
    movements_to: tuple[float, ...] = (1.0, 0.3)  # percent of the work space's length
    correction: int = 1  # the error the movements, the recovery and the plots read
    tolerance: float = 1.5
    window: int = 300
    dense_every: int = 25
    dense_span: int = 500
    plot: tuple[str, ...] = ()  # measure columns to plot (default: the final error, the first movements)


@dataclasses.dataclass(frozen=True)
class Axis:
    """A varied field: where it is varied ("points", "grid" or "sample") and whether its values
    spread on a log scale (log spacing or log-uniform samples), for the plots."""

    field: str
    part: str
    log: bool = False


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A checked SPEC. `base` is the configuration file's dict (its file merged with [base]'s
    tables), `robot` and `variant` the base's; `points` each point's values of the `axes`."""

    source: str
    base_dir: Path
    name: str
    steps: int
    eval_every: int
    eval_targets: int
    seeds: tuple[int, ...]
    base: dict
    robot: str | None
    variant: str | None
    change: dict
    measures: Measures
    axes: tuple[Axis, ...]
    points: tuple[dict, ...]
    text: str = ""  # the SPEC file's text, kept beside the results

    @property
    def fields(self) -> tuple[str, ...]:
        return tuple(a.field for a in self.axes)

    @property
    def n_runs(self) -> int:
        return len(self.points) * len(self.seeds)


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a SPEC file; SpecError (one line) on anything wrong."""
    path = Path(path)
    try:
        data = read_toml(path, "sweep SPEC")
    except ConfigError as exc:
        raise SpecError(str(exc)) from None
    return spec_from_dict(data, source=path.name, base_dir=path.parent, text=path.read_text())


def spec_from_dict(data: dict, source: str = "sweep", base_dir: str | Path = ".", text: str = "") -> SweepSpec:
    f = SpecFields(source)
    f.table("", data, TOP_KEYS)
    base_dir = Path(base_dir)
    steps = f.number("steps", data.get("steps", 10_000), low=1, high=1e9, integer=True)
    eval_every = f.number("eval_every", data.get("eval_every", 100), low=1, high=1e9, integer=True)
    eval_targets = f.number("eval_targets", data.get("eval_targets", 1000), low=1, high=1e6, integer=True)
    seeds = _seeds(f, data.get("seeds", 8))
    base, robot, variant = _base(f, data.get("base", {}), base_dir)
    change = dict(f.table("change", data.get("change", {}), set(CHANGE_KEYS)))
    measures = _measures(f, data.get("measure", {}), steps)
    parts = [("points", *_points(f, data.get("points", []))), ("grid", *_grid(f, data.get("grid", {}))),
             ("sample", *_samples(f, data.get("sample", {})))]
    axes, seen = [], {}
    for part, part_axes, _ in parts:
        for axis in part_axes:
            if axis.field in seen:
                f.fail(f"{part}: {axis.field}", f"is varied in [{seen[axis.field]}] already; vary a field in one part")
            seen[axis.field] = part
            axes.append(axis)
    n_points = math.prod(len(values) for _, _, values in parts)
    if n_points * len(seeds) > MAX_RUNS:
        f.fail("grid", f"makes {n_points:,} points x {len(seeds)} seeds = {n_points * len(seeds):,} runs; "
                       f"at most {MAX_RUNS:,} in one sweep")
    points = tuple({k: v for part in combo for k, v in part.items()}
                   for combo in itertools.product(*(values for _, _, values in parts)))
    name = data.get("name", Path(source).stem)
    name = f.text("name", name) if "name" in data else name
    return SweepSpec(source, base_dir, name, steps, eval_every, eval_targets, seeds, base, robot, variant, change,
                     measures, tuple(axes), points, text)


class SpecFields(Fields):
    """The configuration file's field checks, raising SpecError."""

    def fail(self, field: str, problem: str):
        raise SpecError(f"{self.source}: {field} {problem}")


def _seeds(f: SpecFields, value) -> tuple[int, ...]:
    if isinstance(value, int) and not isinstance(value, bool):
        count = f.number("seeds", value, low=1, high=MAX_SEEDS, integer=True)
        return tuple(range(count))
    if not isinstance(value, list) or not 1 <= len(value) <= MAX_SEEDS:
        f.fail("seeds", f"must be a count (1 to {MAX_SEEDS}) or a list of seeds like [0, 3, 5], got {value!r}"[:160])
    seeds = tuple(f.number(f"seeds[{i}]", s, low=0, high=2**32 - 1, integer=True) for i, s in enumerate(value))
    if len(set(seeds)) != len(seeds):
        f.fail("seeds", f"must not repeat a seed, got {list(seeds)}")
    return seeds


def _base(f: SpecFields, value, base_dir: Path) -> tuple[dict, str | None, str | None]:
    """[base]: the configuration file's dict (`config` read, then its tables on top), robot, variant."""
    table = f.table("base", value, BASE_KEYS)
    data: dict = {}
    if "config" in table:
        name = f.text("base.config", table["config"])
        try:
            data = read_toml(base_dir / name)
        except ConfigError as exc:
            f.fail("base.config:", str(exc))
    for section in SCHEMA:
        if section in table:
            merge(data.setdefault(section, {}), f.table(f"base.{section}", table[section], SCHEMA[section]))
    if isinstance(data.get("learning"), dict) and "seeds" in data["learning"]:
        f.fail("base.learning.seeds", "is the sweep's: give seeds = N (or a list) at the top of the SPEC")
    robot = f.text("base.robot", table["robot"]) if "robot" in table else None
    variant = f.text("base.variant", table["variant"]) if "variant" in table else None
    return data, robot, variant


def merge(into: dict, extra: dict) -> dict:
    """Merge the nested dict `extra` into `into` (tables merged key by key, other values replaced)."""
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            merge(into[key], value)
        else:
            into[key] = value
    return into


def _measures(f: SpecFields, value, steps: int) -> Measures:
    table = f.table("measure", value, MEASURE_KEYS)
    values = {}
    if "errors_at" in table:
        at = table["errors_at"]
        if not isinstance(at, list):
            f.fail("measure.errors_at", f"must be a list of steps like [1000, 3000], got {at!r}")
        values["errors_at"] = tuple(sorted({f.number(f"measure.errors_at[{i}]", t, low=0, high=steps, integer=True)
                                            for i, t in enumerate(at)}))
    if "movements_to" in table:
        levels = table["movements_to"]
        if not isinstance(levels, list):
            f.fail("measure.movements_to", f"must be a list of percentages like [1, 0.3], got {levels!r}")
        values["movements_to"] = tuple(f.number(f"measure.movements_to[{i}]", p, low=0, high=100, low_open=True)
                                       for i, p in enumerate(levels))
    if "correction" in table:
        values["correction"] = f.number("measure.correction", table["correction"], low=0, high=2, integer=True)
    if "recovery" in table:
        rec = f.table("measure.recovery", table["recovery"], RECOVERY_KEYS)
        if "tolerance" in rec:
            values["tolerance"] = f.number("measure.recovery.tolerance", rec["tolerance"], low=1)
        for key in ("window", "dense_every", "dense_span"):
            if key in rec:
                values[key] = f.number(f"measure.recovery.{key}", rec[key], low=1, high=steps, integer=True)
    if "plot" in table:
        plot = table["plot"]
        if not isinstance(plot, list) or not plot:
            f.fail("measure.plot", f"must be a list of measure columns like [\"error_corr1_final\"], got {plot!r}")
        values["plot"] = tuple(f.text(f"measure.plot[{i}]", p) for i, p in enumerate(plot))
    return Measures(**values)


def check_field(f: SpecFields, where: str, field) -> str:
    """A variable field's name: robot, variant, change.KEY or a configuration file's table.key[.key]."""
    if not isinstance(field, str) or not field:
        f.fail(where, f"must name fields, got {field!r}")
    if field in ("robot", "variant"):
        return field
    head, _, rest = field.partition(".")
    if head == "change":
        if rest not in CHANGE_KEYS:
            f.fail(f"{where}.{field}", f"is not a field of [change] (known: {', '.join(CHANGE_KEYS)})")
        return field
    if head not in SCHEMA or not rest:
        f.fail(f"{where}.{field}", "is not a field (robot, variant, change.KEY or a configuration table.key such "
                                   "as schedules.eps.initial)")
    key = rest.split(".")[0]
    if key not in SCHEMA[head]:
        f.fail(f"{where}.{field}", f"is not a known key (known in [{head}]: {', '.join(sorted(SCHEMA[head]))})")
    if field == "learning.seeds":
        f.fail(f"{where}.{field}", "cannot vary: the seeds are the sweep's (seeds = N at the top of the SPEC)")
    return field


def _points(f: SpecFields, value) -> tuple[list[Axis], list[dict]]:
    if not isinstance(value, list) or not all(isinstance(p, dict) for p in value):
        f.fail("points", "must be an array of tables ([[points]] field = value)")
    if not value:
        return [], [{}]
    fields = list(dict.fromkeys(check_field(f, f"points[{i}]", k) for i, p in enumerate(value) for k in p))
    for i, p in enumerate(value):
        missing = [k for k in fields if k not in p]
        if missing:
            f.fail(f"points[{i}]", f"must give every field the points vary ({', '.join(fields)}); "
                                   f"{missing[0]} is missing")
    return [Axis(k, "points") for k in fields], [dict(p) for p in value]


def _grid(f: SpecFields, value) -> tuple[list[Axis], list[dict]]:
    if not isinstance(value, dict):
        f.fail("grid", f"must be a table of field = values, got {value!r}"[:160])
    table = value
    axes, columns = [], []
    for field, values in table.items():
        check_field(f, "grid", field)
        where = f"grid.{field}"
        log = False
        if isinstance(values, dict):
            form = [k for k in GRID_FORMS if k in values]
            extra = sorted(set(values) - set(GRID_FORMS) - {"count"})
            if len(form) != 1 or extra or "count" not in values:
                f.fail(where, "must be a list of values, or { linear = [lo, hi], count = n } or "
                              "{ log = [lo, hi], count = n }")
            log = form[0] == "log"
            lo, hi = _bounds(f, f"{where}.{form[0]}", values[form[0]], positive=log)
            count = f.number(f"{where}.count", values["count"], low=1, high=MAX_RUNS, integer=True)
            values = [_tidy(v) for v in (np.geomspace(lo, hi, count) if log else np.linspace(lo, hi, count))]
        elif not isinstance(values, list) or not values:
            f.fail(where, f"must be a non-empty list of values, got {values!r}"[:160])
        axes.append(Axis(field, "grid", log))
        columns.append(values)
    return axes, [dict(zip(table, combo)) for combo in itertools.product(*columns)]


def _samples(f: SpecFields, value) -> tuple[list[Axis], list[dict]]:
    if not isinstance(value, dict):
        f.fail("sample", f"must be a table, got {value!r}")
    if not value:
        return [], [{}]
    if "count" not in value:
        f.fail("sample.count", "is missing (how many samples)")
    count = f.number("sample.count", value["count"], low=1, high=MAX_RUNS, integer=True)
    seed = f.number("sample.seed", value.get("seed", 0), low=0, high=2**32 - 1, integer=True)
    draws = {}
    for field in sorted(k for k in value if k not in ("count", "seed")):  # sorted: the file's order does not matter
        check_field(f, "sample", field)
        dist = value[field]
        where = f"sample.{field}"
        form = [k for k in SAMPLE_FORMS if isinstance(dist, dict) and k in dist]
        if not isinstance(dist, dict) or len(form) != 1 or len(dist) != 1:
            f.fail(where, "must be one of { uniform = [lo, hi] }, { log_uniform = [lo, hi] }, "
                          "{ integers = [lo, hi] }, { choice = [a, b, ...] }")
        form = form[0]
        if form == "choice":
            if not isinstance(dist["choice"], list) or not dist["choice"]:
                f.fail(f"{where}.choice", "must be a non-empty list of values")
            draws[field] = (form, dist["choice"])
        else:
            draws[field] = (form, _bounds(f, f"{where}.{form}", dist[form], positive=form == "log_uniform",
                                          integer=form == "integers"))
    samples = []
    for i in range(count):
        rng = np.random.default_rng([seed, i])  # sample i alone decides its values
        samples.append({field: _draw(rng, form, arg) for field, (form, arg) in draws.items()})
    return [Axis(k, "sample", draws[k][0] == "log_uniform") for k in draws], samples


def _draw(rng: np.random.Generator, form: str, arg):
    if form == "choice":
        return arg[int(rng.integers(len(arg)))]
    lo, hi = arg
    if form == "integers":
        return int(rng.integers(lo, hi + 1))
    if form == "log_uniform":
        return float(math.exp(math.log(lo) + (math.log(hi) - math.log(lo)) * rng.random()))
    return float(lo + (hi - lo) * rng.random())


def _bounds(f: SpecFields, where: str, value, positive: bool = False, integer: bool = False) -> tuple:
    if not isinstance(value, list) or len(value) != 2:
        f.fail(where, f"must be two numbers [lo, hi], got {value!r}"[:160])
    lo, hi = (f.number(f"{where}[{i}]", v, low=0 if positive else None, low_open=positive, integer=integer)
              for i, v in enumerate(value))
    if not hi >= lo:
        f.fail(f"{where}[1]", f"must be >= {where}[0] = {lo}, got {hi}")
    return lo, hi


def _tidy(x: float) -> float:
    """A spaced grid value to 12 significant digits (0.1 rather than 0.10000000000000002)."""
    return float(f"{float(x):.12g}")
