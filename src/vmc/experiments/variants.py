"""Several variants side by side: the same protocol, a change of the world, recovery and final errors.

A variant is a name and a `Config`; `parse_variant` builds one from a short token ("default", "book",
"relearn", "rapid", "gas:100", "lattice:50", "sensor:1024:centroid:0.3", "rendered:512", combined with
"+"). `run_variant`
learns all seeds of a variant in lockstep, makes a `Change` (lengthen the last segment, or shift
a camera — the learner is never told), and measures the positioning error as docs/model.md §5 does,
densely (every `dense_every` steps) for `dense_span` steps after the change, so recovery is seen.
`recovery` reads off how many steps the error needs to come back within a factor of its value
just before the change. `compare` runs a list of variants and writes one CSV, one PNG and a
Markdown table.
"""

from __future__ import annotations

import csv
import dataclasses
import os
import time
import warnings
from typing import Callable, Sequence

import numpy as np

from ..model.config import Config, ConfigError
from ..model.evaluation import positioning_error
from ..core.checks import ExperimentError
from .curves import Curve
from ..model.learner import Learner
from .protocol import Driver, Event, Plan
from ..beyond.rapid import RapidConfig
from ..beyond.relearn import RelearnConfig
from ..world.rendered import parse_rendered
from ..world.sensors import parse_sensor

CHANGE_KINDS = ("extend", "shift", "none")
# Node counts the lattice can take without a shape given (shape axes ordered like the box's x, y, z).
NODE_SHAPES = {336: (7, 12, 4), 168: (6, 7, 4), 100: (5, 5, 4), 50: (5, 5, 2), 24: (3, 4, 2)}


@dataclasses.dataclass(frozen=True)
class Change:
    """A sudden change of the world after `at` steps: "extend" the last segment by `extension`, or
    "shift" camera `camera` (1 or 2) by `shift` = (dx, dy, dz, yaw_deg, pitch_deg); "none" for none.
    The change itself is a `vmc.experiments.protocol.Event` (`event`)."""

    kind: str = "extend"
    at: int = 7000
    camera: int = 2
    shift: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    extension: float | None = None  # None: the config's extension

    def __post_init__(self):
        if self.kind not in CHANGE_KINDS:
            raise ExperimentError(f"unknown change {self.kind!r}; choose one of {list(CHANGE_KINDS)}")
        event = self.event  # checks the step, camera and shift
        if event is not None:
            object.__setattr__(self, "shift", event.shift)

    @property
    def event(self) -> Event | None:
        if self.kind == "none":
            return None
        return Event(self.at, self.kind, self.camera, self.shift, self.extension)

    def apply(self, learner: Learner) -> None:
        if self.event is not None:
            self.event.apply(learner)

    def describe(self) -> str:
        return "no change" if self.event is None else self.event.describe()


def parse_shift(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(p) for p in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 5 or not np.all(np.isfinite(values)):
        raise ExperimentError(f"--shift must be five numbers dx,dy,dz,yaw_deg,pitch_deg, got {text!r}")
    return values


def nodes_shape(nodes: int) -> tuple[int, int, int]:
    if nodes not in NODE_SHAPES:
        raise ConfigError(f"no standard lattice for {nodes} nodes; choose one of {sorted(NODE_SHAPES)} "
                          "or give the shape (e.g. lattice:5x5x4)")
    return NODE_SHAPES[nodes]


def parse_variant(token: str, base: Config) -> tuple[str, Config]:
    """A variant token -> (name, config). Parts joined by "+":

    default (vmc's rule, unchanged), book (the literal text's rule, Config.book), relearn, rapid, gas[:N],
    lattice[:N or AxBxC], sensor:PIXELS[:MODE[:NOISE_PX]], rendered[:PIXELS[:MARKER_RADIUS]]
    (rendered cameras: pictures and a detector, docs/cameras.md).
    """
    config = base
    for part in token.split("+"):
        head, _, rest = part.partition(":")
        if head == "default":
            continue
        if head == "book":
            config = config.as_book()
            continue
        if head == "relearn":
            config = config.replace(relearn=RelearnConfig())
        elif head == "rapid":
            config = config.replace(rapid=RapidConfig())
        elif head == "gas":
            n = int(rest) if rest else config.n_nodes
            config = config.replace(input_map="gas", lattice_shape=(n, 1, 1))
        elif head == "lattice":
            if "x" in rest:
                shape = tuple(int(p) for p in rest.split("x"))
            else:
                shape = nodes_shape(int(rest)) if rest else config.lattice_shape
            config = config.replace(input_map="lattice", lattice_shape=shape)
        elif head == "sensor":
            sensor = parse_sensor(rest)
            config = config.replace(sensors=(sensor, sensor), rendered=None)
        elif head == "rendered":
            config = config.replace(rendered=parse_rendered(rest), sensors=None)
        else:
            raise ConfigError(f"unknown variant part {head!r} in {token!r}; use default, book, relearn, rapid, gas[:N], "
                              "lattice[:N], sensor:PIXELS[:MODE[:NOISE]], rendered[:PIXELS[:MARKER]] joined by '+'")
    return token, config


@dataclasses.dataclass
class VariantResult:
    """A variant's curve (`extended` marks evaluations after the change) and its detector's alarms."""

    name: str
    curve: Curve
    change: Change
    alarms: list[tuple[int, int]]  # (seed, step)
    config: Config


def run_variant(config: Config, steps: int = 10_000, change: Change = Change(), eval_every: int = 100,
                dense_every: int = 25, dense_span: int = 500, eval_targets: int = 1000,
                progress: Callable[[int, int], None] | None = None, name: str = "",
                evaluations: Sequence[int] = ()) -> VariantResult:
    """Learn, change the world once, and measure (before and just after the change, densely after
    it, and at the further steps `evaluations`)."""
    at = change.at if change.kind != "none" else None
    if at is not None and not 0 < at <= steps:
        raise ExperimentError(f"change step {at} lies outside the run (1..{steps})")
    started = time.perf_counter()
    learner = Learner(config)
    out_step, out_changed, out_err = [], [], []
    changed = []

    def measure(learner):
        out_step.append(learner.t)
        out_changed.append(bool(changed))
        out_err.append(positioning_error(learner, eval_targets, corrections=2))

    plan = Plan.change(steps, change.event, eval_every, dense_every, dense_span, tuple(evaluations))
    Driver(learner, plan, evaluate=measure, on_event=changed.append, progress=progress).run()
    curve = Curve(np.array(out_step), np.array(out_changed), np.array(out_err), tuple(config.seeds), at,
                  time.perf_counter() - started, tuple(int(d) for d in learner.diverged_at),
                  config.workspace.length, tuple(int(n) for n in learner.redrawn_count),
                  tuple(int(n) for n in learner.unseen_count))
    alarms = [] if learner.relearn is None else [(config.seeds[k], t) for k, t in learner.relearn.alarms]
    return VariantResult(name, curve, change, alarms, config)


@dataclasses.dataclass
class Recovery:
    """Per seed (K,): error just before / just after the change, steps to come back within
    `tolerance` × the value before (-1: not within the run), the error `window` steps after, final;
    median_steps: steps until the median over seeds is back within tolerance of the median before
    (NaN: not within the run)."""

    before: np.ndarray
    after: np.ndarray
    steps: np.ndarray
    at_window: np.ndarray
    final: np.ndarray
    tolerance: float
    window: int
    median_steps: float

    def recovered(self, within: int | None = None) -> int:
        within = self.window if within is None else within
        return int(np.sum((self.steps >= 0) & (self.steps <= within)))


def recovery(curve: Curve, column: int = 1, tolerance: float = 1.5, window: int = 300) -> Recovery:
    """Recovery after the curve's change (`extend_at`), from the error after `column` corrections."""
    at = curve.extend_at
    if at is None:
        raise ExperimentError("the curve has no change to recover from")
    e = curve.errors[:, :, column]
    before = e[np.flatnonzero((curve.step == at) & ~curve.extended)[-1]]
    after_idx = np.flatnonzero(curve.extended)
    after = e[after_idx[0]]
    steps = np.full(e.shape[1], -1)
    for k in range(e.shape[1]):
        ok = after_idx[e[after_idx, k] <= tolerance * before[k]]
        if len(ok):
            steps[k] = curve.step[ok[0]] - at
    med_before = np.median(before)
    med = np.median(e[after_idx], axis=1)
    ok = after_idx[med <= tolerance * med_before]
    hits = np.flatnonzero(curve.step == at + window)
    at_window = e[hits[-1]] if len(hits) else np.full(e.shape[1], np.nan)
    median_steps = float(curve.step[ok[0]] - at) if len(ok) else float("nan")
    return Recovery(before, after, steps, at_window, e[-1], tolerance, window, median_steps)


# --- several variants side by side -------------------------------------------------------------


def compare(variants: Sequence[tuple[str, Config]], out_dir: str, steps: int = 10_000,
            change: Change = Change(), eval_every: int = 100, dense_every: int = 25, dense_span: int = 500,
            eval_targets: int = 1000, title: str | None = None, plot: bool = True,
            progress: Callable[[str, int, int], None] | None = None, command: str = "") -> list[VariantResult]:
    """Run each variant, write compare.csv, compare.png and compare.md into `out_dir`."""
    os.makedirs(out_dir, exist_ok=True)
    results = []
    for name, config in variants:
        cb = (lambda t, n, _name=name: progress(_name, t, n)) if progress is not None else None
        results.append(run_variant(config, steps, change, eval_every, dense_every, dense_span, eval_targets,
                                   cb, name))
    write_csv(results, os.path.join(out_dir, "compare.csv"))
    with open(os.path.join(out_dir, "compare.md"), "w") as f:
        f.write(table(results, command) + "\n")
    if plot:
        plot_compare(results, os.path.join(out_dir, "compare.png"), title)
    return results


def write_csv(results: Sequence[VariantResult], path: str) -> None:
    """variant, step, seed, changed, error_gross, error_corr1, error_corr2 (one row per evaluation and seed)."""
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(("variant", "step", "seed", "changed", "error_gross", "error_corr1", "error_corr2"))
        for r in results:
            for row in r.curve.rows():
                writer.writerow((r.name,) + row[:3] + tuple(f"{x:.4g}" for x in row[3:]))


def table(results: Sequence[VariantResult], command: str = "", column: int = 1) -> str:
    """Markdown: per variant, medians over seeds of the error after one correction around the change."""
    lines = []
    if command:
        lines.append(f"`{command}`\n")
    has_change = results and results[0].curve.extend_at is not None
    if has_change:
        at = results[0].curve.extend_at
        lines.append(f"| variant | movements to 1 % | movements to 0.3 % | before (t={at}) | right after | t={at}+300 | "
                     f"steps to ≤1.5× before (median; seeds ≤300) | final | alarms before / after the change |")
        lines.append("|---|---|---|---|---|---|---|---|---|")
    else:
        lines.append("| variant | movements to 1 % | movements to 0.3 % | t=6000 | final | alarms |")
        lines.append("|---|---|---|---|---|---|")
    notes = []
    for r in results:
        K = len(r.curve.seeds)
        if not np.all(np.isfinite(r.curve.errors)):  # NaN figures are none: where it diverged instead
            lines.append(f"| {r.name} | {r.curve.divergence()} |" + " — |" * (7 if has_change else 4))
            continue
        reach = " | ".join(_movements_cell(r.curve, level, column) for level in (0.01, 0.003))
        div = [s for s, d in zip(r.curve.seeds, r.curve.diverged_at or ()) if d >= 0]
        seeing = r.curve.seeing()
        if seeing:
            notes.append(f"{r.name}: " + "; ".join(seeing))
        if div:
            notes.append(f"{r.name}: seed(s) {div} diverged and stopped learning (medians include them)")
        if has_change:
            rec = recovery(r.curve, column)
            ms = "—" if np.isnan(rec.median_steps) else f"{rec.median_steps:.0f}"
            early = sum(1 for _, t in r.alarms if t < r.curve.extend_at)
            late = sum(1 for _, t in r.alarms if t >= r.curve.extend_at)
            alarm = "—" if r.config.relearn is None else f"{early} / {late}"
            win = "—" if np.all(np.isnan(rec.at_window)) else f"{np.nanmedian(rec.at_window):.5f}"
            lines.append(f"| {r.name} | {reach} | {np.median(rec.before):.5f} | {np.median(rec.after):.5f} | "
                         f"{win} | {ms} ({rec.recovered()}/{K}) | "
                         f"{np.median(rec.final):.5f} | {alarm} |")
        else:
            at6000 = r.curve.at(6000)
            e6 = "—" if at6000 is None else f"{np.median(at6000[:, column]):.5f}"
            alarm = "—" if r.config.relearn is None else f"{len(r.alarms)}"
            lines.append(f"| {r.name} | {reach} | {e6} | {np.median(r.curve.errors[-1, :, column]):.5f} | {alarm} |")
    lines.extend(f"\n{note}" for note in notes)
    return "\n".join(lines)


def movements_to(curve: Curve, level: float, column: int = 1) -> tuple[float, float]:
    """Learning steps (movements) until the error after `column` corrections is first at or below
    `level` × the work space's length, before any change: (median over seeds, last seed); NaN if
    not within the evaluations (their spacing is the resolution)."""
    limit = level * curve.workspace_length
    keep = ~curve.extended
    step, e = curve.step[keep], curve.errors[keep][:, :, column]

    def first(ok):
        hits = np.flatnonzero(ok)
        return float(step[hits[0]]) if len(hits) else float("nan")

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        median = first(np.nanmedian(e, axis=1) <= limit)
    seeds = [first(e[:, k] <= limit) for k in range(e.shape[1])]
    return median, float("nan") if np.isnan(seeds).any() else max(seeds)


def _movements_cell(curve: Curve, level: float, column: int) -> str:
    median, last = movements_to(curve, level, column)
    if np.isnan(median):
        return "—"
    return f"{median:.0f} (every seed: {'—' if np.isnan(last) else f'{last:.0f}'})"


def plot_compare(results: Sequence[VariantResult], path: str, title: str | None = None, column: int = 1,
                 zoom: int = 1000) -> None:
    """Median (line) and quartiles (band) of the error after one correction per variant, log scale;
    right panel: zoom on the `zoom` steps after the change."""
    from .plots import _pyplot

    plt, _ = _pyplot()
    has_change = results[0].curve.extend_at is not None
    fig, axes = plt.subplots(1, 2 if has_change else 1, figsize=(12 if has_change else 8, 4.8),
                             layout="constrained", squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for i, r in enumerate(results):
            c = r.curve
            e = c.errors[:, :, column]
            q1, med, q3 = np.nanpercentile(e, [25, 50, 75], axis=1)
            for ax in axes[0]:
                ax.fill_between(c.step, q1, q3, color=colours[i % len(colours)], alpha=0.2, linewidth=0)
                ax.plot(c.step, med, color=colours[i % len(colours)], lw=1.4, label=r.name)
    for j, ax in enumerate(axes[0]):
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.25)
        ax.set_xlabel("learning steps")
        if has_change:
            at = results[0].curve.extend_at
            ax.axvline(at, color="k", lw=0.8, ls="--")
            if j == 1:
                ax.set_xlim(at - 200, at + zoom)
                ax.axvline(at + 300, color="tab:red", lw=0.8, ls=":")
                before = np.median(recovery(results[0].curve, column).before)
                ax.axhline(1.5 * before, color="tab:red", lw=0.8, ls=":")
                window = [np.nanmedian(r.curve.errors[(r.curve.step >= at - 200) & (r.curve.step <= at + zoom), :,
                                                      column], axis=1) for r in results]
                lo, hi = min(np.nanmin(x) for x in window), max(np.nanmax(x) for x in window)
                ax.set_ylim(0.7 * lo, 1.4 * hi)
                ax.set_title(f"zoom: {results[0].change.describe()};\nred: +300 steps and 1.5 × the error before",
                             fontsize=9)
    axes[0][0].set_xlim(0, results[0].curve.step[-1])
    axes[0][0].set_ylabel(f"mean positioning error after {column} correction(s)")
    axes[0][0].legend(fontsize=8, loc="upper right")
    axes[0][0].set_title(title or f"median and quartiles over {len(results[0].curve.seeds)} seeds", fontsize=10)
    fig.savefig(path, dpi=90)
    plt.close(fig)


# --- the command line (vmc curve's beyond-the-book flags, vmc compare) ----------------------------


def apply_flags(config: Config, args) -> Config:
    """Config with the beyond-the-book flags applied: --sensor, --relearn, --rapid, --input-map, --nodes."""
    changes = {}
    sensor = getattr(args, "sensor", None)
    if sensor and sensor.split(":")[0] == "rendered":
        changes["rendered"] = parse_rendered(sensor)
    elif sensor:
        model = parse_sensor(sensor)
        changes["sensors"] = (model, model)
    if getattr(args, "relearn", False):
        changes["relearn"] = RelearnConfig()
    if getattr(args, "rapid", False):
        changes["rapid"] = RapidConfig()
    input_map = getattr(args, "input_map", None) or "lattice"
    nodes = getattr(args, "nodes", None)
    if input_map != "lattice":
        changes["input_map"] = input_map
    if nodes is not None:
        changes["lattice_shape"] = (nodes, 1, 1) if input_map == "gas" else nodes_shape(nodes)
    elif input_map == "gas":
        changes["lattice_shape"] = (config.n_nodes, 1, 1)
    return config.replace(**changes) if changes else config


def change_from_args(args, steps: int) -> Change | None:
    """The Change --shift-camera/--shift-at/--shift describe, or None without --shift-at."""
    at = getattr(args, "shift_at", None)
    if at is None:
        return None
    if not 0 < at <= steps:
        raise ExperimentError(f"--shift-at {at} lies outside the run (1..{steps})")
    return Change("shift", at, camera=args.shift_camera, shift=parse_shift(args.shift))


def curve_with_change(config: Config, change: Change, args, progress=None) -> tuple[list[str], VariantResult]:
    """`vmc curve` with a camera shift: curve.csv (the `extended` column marks "after the change"),
    curve.png, the summary and the recovery; returns the files written and the run's result."""
    result = run_variant(config, args.steps, change, args.eval_every, eval_targets=args.eval_targets,
                         progress=progress, name=" + ".join(n for n, on in (("relearn", config.relearn), ("rapid", config.rapid)) if on is not None)
                         or "default rule")
    out = args.out
    csv_path = os.path.join(out, "curve.csv")
    result.curve.write_csv(csv_path)
    written = [csv_path]
    if not args.no_plot:
        png = os.path.join(out, "curve.png")
        plot_compare([result], png, title=f"{len(config.seeds)} seed(s): {change.describe()}")
        written.append(png)
    print(result.curve.summary().replace("before ext.", "before change").replace("after ext.", "after change"))
    print(table([result]))
    return written, result
