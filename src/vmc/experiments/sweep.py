"""`vmc sweep SPEC --out DIR`: thousands of runs over schedules, robots and variants, one table.

    spec = load_spec("docs/sweeps/arm3-schedules.toml")       # vmc.experiments.sweep_spec
    result = run_sweep(spec, "out/arm3", engine="local")      # or engine="ray", address=...
    result.table                                              # DIR/results.parquet, one row per run

The pieces: `sweep_spec` reads and checks the SPEC; `sweep_runs` makes each point a Config, each
run a key, and trains and measures units of runs; `sweep_store` keeps the outcome rows on disk as
they arrive and reads them back to resume; `sweep_engines` runs the units in local worker
processes or on a Ray cluster; `sweep_report` writes the summary and the plots. This module puts
them in order: check everything, skip what DIR already holds, run the rest with a progress line,
then write DIR/results.parquet (the SPEC's runs in its order), DIR/summary.md and the figures.

Nothing here depends on the engine, the number of workers, the batching or an interruption: the
same SPEC gives the same results.parquet, byte for byte (tests/test_sweep*.py).
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
from pathlib import Path

from ..core import limits
from ..model.evaluation import positioning_error
from ..model.learner import Learner
from .sweep_engines import Batcher, LocalEngine, RayEngine
from .sweep_runs import Point, PointResolver, Unit, make_units, measure_columns, movements_column, failed_row
from .sweep_spec import SpecError, SweepSpec
from .sweep_store import RESULTS, ResultStore, SweepError, write_table
from . import sweep_report

ENGINES = ("local", "ray")


@dataclasses.dataclass
class SweepResult:
    """What a sweep wrote and did: `rows` of results.parquet, the runs run now and found done."""

    out_dir: Path
    rows: list[dict]
    fields: list[str]
    ran: int
    reused: int
    seconds: float
    files: list[Path]
    worker_deaths: int = 0

    @property
    def table(self) -> Path:
        return self.out_dir / RESULTS

    def counts(self) -> dict[str, int]:
        out = {"ok": 0, "diverged": 0, "error": 0}
        for r in self.rows:
            out[r["status"]] += 1
        return out


class Progress:
    """One line on stderr: runs done, runs per second, the time left, how many diverged or failed;
    rewritten in place on a terminal (at most twice a second), a new line every 10 % otherwise."""

    def __init__(self, total: int, enabled: bool = True, stream=None, label: str = "sweep"):
        self.total, self.enabled, self.label = total, enabled, label
        self.stream = stream if stream is not None else sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.started = time.perf_counter()
        self.done = self.diverged = self.failed = 0
        self.shown, self.last = -1, -math.inf

    def update(self, rows: list[dict]) -> None:
        self.done += len(rows)
        self.diverged += sum(r["status"] == "diverged" for r in rows)
        self.failed += sum(r["status"] == "error" for r in rows)
        if not self.enabled or not self.total:
            return
        now = time.perf_counter()
        tenth = 10 * self.done // self.total
        if (self.tty and now - self.last < 0.5 and self.done < self.total) or (not self.tty and tenth == self.shown):
            return
        self.shown, self.last = tenth, now
        self.stream.write(("\r" if self.tty else "") + self.line().ljust(100 if self.tty else 0)
                          + ("\n" if not self.tty or self.done >= self.total else ""))
        self.stream.flush()

    def line(self) -> str:
        elapsed = time.perf_counter() - self.started
        rate = self.done / elapsed if elapsed > 0 else 0.0
        left = f", about {duration((self.total - self.done) / rate)} left" if 0 < self.done < self.total else ""
        bad = f"; {self.diverged} diverged, {self.failed} failed" if self.diverged or self.failed else ""
        width = 24
        filled = int(width * self.done / self.total)
        bar = "#" * filled + "-" * (width - filled)
        return (f"{self.label} [{bar}] {self.done}/{self.total} runs ({100 * self.done // self.total} %), "
                f"{rate:.2f} runs/s, {duration(elapsed)}{left}{bad}")


def duration(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60} min {seconds % 60:02d} s"
    return f"{seconds // 3600} h {seconds % 3600 // 60:02d} min"


def check_sizes(spec: SweepSpec, points: list[Point], lockstep: int) -> None:
    """Refuse, before anything runs, evaluations or curves too big for this machine (vmc.core.limits)."""
    runnable = [p for p in points if not p.failure]
    if not runnable:
        return
    big = max(runnable, key=lambda p: p.config.n_nodes)
    k = min(lockstep, len(spec.seeds))
    try:
        limits.check_targets(spec.eval_targets, k, big.config.n_nodes, 7, f"{spec.source}: eval_targets")
        limits.check_evaluations(spec.steps, spec.eval_every, k, f"{spec.source}: steps")
    except limits.LimitError as exc:
        raise SpecError(str(exc)) from None


def warm_up(units: list[Unit]) -> None:
    """Load (or compile) the compiled rule and evaluation here, once per kind of learner, before
    the workers start: they then load numba's cache instead of each compiling it again."""
    seen = set()
    for u in units:
        c = u.config
        kind = (c.arm, c.ee_link, c.null_space, c.metric, c.max_theta_step is None, c.input_map,
                c.relearn is None, c.sensors is None, c.rapid is None)
        if kind in seen:
            continue
        seen.add(kind)
        try:
            learner = Learner(c.with_seeds(c.seeds[:1]))
            learner.step(2)
            positioning_error(learner, 4, corrections=2)
        except Exception:  # the run itself will say what is wrong, in its row
            pass


def make_engine(engine: str, workers: int | None, address: str | None, retries: int):
    if engine == "local":
        return LocalEngine(workers, retries)
    if engine == "ray":
        return RayEngine(workers, address, retries)
    raise SweepError(f"unknown engine {engine!r}; choose one of {list(ENGINES)}")


class Sweep:
    """A checked sweep: every point resolved (a SpecError before anything is written), then `run`."""

    def __init__(self, spec: SweepSpec, lockstep: int = 8):
        self.spec, self.lockstep = spec, lockstep
        self.resolver = PointResolver(spec)
        self.points = self.resolver.points()
        check_sizes(spec, self.points, lockstep)
        has_change = any(p.change.kind != "none" for p in self.points)
        self.columns = measure_columns(self.resolver.protocol, has_change)
        self.plotted = plot_measures(spec, [n for n, _ in self.columns])

    def run(self, out_dir: str | os.PathLike, engine: str = "local", workers: int | None = None,
            address: str | None = None, retries: int = 2, plot: bool = True, progress: bool = True,
            command: str = "", log=print) -> SweepResult:
        """Run every run that `out_dir` does not hold yet, then write the table and the report."""
        spec, points, started = self.spec, self.points, time.perf_counter()
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        store = ResultStore(out)
        deaths = 0
        try:
            if spec.text:
                (out / "spec.toml.tmp").write_text(spec.text)
                os.replace(out / "spec.toml.tmp", out / "spec.toml")
            outcomes = store.load()
            for part in store.set_aside:
                log(f"sweep: set aside an unreadable part, its runs run again: {part}")
            keys = {p.key(s) for p in points if not p.failure for s in spec.seeds}
            done = keys & set(outcomes)
            units = make_units(points, spec.seeds, done, self.resolver.protocol, self.lockstep)
            todo = sum(len(u.keys) for u in units)
            summary = (f"sweep {spec.name}: {len(points)} point(s) x {len(spec.seeds)} seed(s) = {spec.n_runs} runs; "
                       f"{len(done)} done before, {todo} to run")
            if not units:
                log(summary)
            else:
                runner = make_engine(engine, workers, address, retries)
                try:
                    runner.start()  # the workers start while this process warms numba's cache up
                    warm_up(units)
                    log(f"{summary} on {runner.name} with {runner.workers} worker(s)")
                    bar = Progress(todo, progress)

                    def on_rows(unit, rows):
                        store.add(rows)
                        outcomes.update((r["key"], r) for r in rows)
                        bar.update(rows)

                    runner.run(Batcher(units, runner.workers, runner.seconds), on_rows)
                finally:
                    store.flush()
                    deaths = getattr(runner, "deaths", 0)
                    runner.close()
            store.compact(outcomes)
            rows = table_rows(spec, points, outcomes, self.resolver.protocol, self.columns)
            write_table(out / RESULTS, rows, list(spec.fields), self.columns)
            files = [out / RESULTS] + report(spec, rows, self.columns, out, self.plotted if plot else [], command)
        finally:
            store.close()
        return SweepResult(out, rows, list(spec.fields), todo, len(done), time.perf_counter() - started, files,
                           deaths)


def run_sweep(spec: SweepSpec, out_dir: str | os.PathLike, engine: str = "local", workers: int | None = None,
              address: str | None = None, retries: int = 2, lockstep: int = 8, **options) -> SweepResult:
    """Sweep(spec, lockstep).run(out_dir, ...): check every point, then run what DIR does not hold."""
    return Sweep(spec, lockstep).run(out_dir, engine, workers, address, retries, **options)


def table_rows(spec: SweepSpec, points: list[Point], outcomes: dict, protocol, columns) -> list[dict]:
    """The rows of results.parquet: every run of the SPEC in its order, with its point's values."""
    rows = []
    for p in points:
        for i, seed in enumerate(spec.seeds):
            key = p.key(seed)
            found = outcomes.get(key) if not p.failure else None
            outcome = found or failed_row(key, seed, "error", p.failure or "not run", protocol, True)
            row = {"run": p.index * len(spec.seeds) + i, "point": p.index, "seed": seed, "key": key, **p.values}
            for name, kind in columns:  # a point without a change has no recovery columns: NaN
                row[name] = outcome.get(name, math.nan if kind == "float" else -1 if kind == "int" else "")
            rows.append(row)
    return rows


def plot_measures(spec: SweepSpec, names: list[str]) -> list[str]:
    """The measures the figures show (measure.plot, else the final error and the first movements),
    checked before anything runs."""
    m = spec.measures
    measures = list(m.plot) or [f"error_corr{m.correction}_final"] + [movements_column(x) for x in m.movements_to[:1]]
    for i, x in enumerate(measures):
        if x not in names[3:]:
            raise SpecError(f"{spec.source}: measure.plot[{i}] {x!r} is not a measure (known: {', '.join(names[3:])})")
    return measures


def report(spec: SweepSpec, rows: list[dict], columns, out: Path, measures: list[str], command: str) -> list[Path]:
    """summary.md and the figures (of `measures`; none if empty); returns the files written."""
    text = sweep_report.summary(rows, list(spec.fields), [n for n, _ in columns], spec.name, command,
                                spec.measures.correction)
    (out / "summary.md.tmp").write_text(text)
    os.replace(out / "summary.md.tmp", out / "summary.md")
    files = [out / "summary.md"]
    if measures and spec.axes:
        files += sweep_report.plots(rows, list(spec.axes), measures, out, spec.name)
    return files
