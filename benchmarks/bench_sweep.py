"""How fast vmc sweep runs, against a bare loop of run_curve in one process (docs/sweeps.md, "Speed").

    python benchmarks/bench_sweep.py              # 1000 runs (125 points x 8 seeds), a few minutes
    python benchmarks/bench_sweep.py --runs 200   # a quicker look

Every figure is wall time of the same 1000 runs (the arm3 book set-up with two sampled schedule
values, 2000 steps, an evaluation of 300 targets every 250 steps):

- a bare loop of run_curve in this process, one learner per point (its 8 seeds in lockstep, as the
  sweep trains them) and one per run (each seed alone);
- the local engine with 1 worker process and with 2 (`--workers`), from the start of the sweep to
  its table (worker start-up, numba's cache loaded by each worker, writing the parts and the table);
- Ray on a local cluster of 2 CPUs (`ray.init(num_cpus=2)`, its start-up timed apart);
- a sweep killed with SIGKILL halfway (a real `vmc sweep` process, 2 workers) and run again: the
  rerun's time against the uninterrupted sweep's, and whether the tables are equal byte for byte;
- a worker's start: a fresh process importing vmc and loading the compiled rule from numba's cache;
- the CPU of one run in the sweep's code (run_unit: the run and its measures) against run_curve,
  the two taking turns unit by unit, so that the machine's load touches both alike.

On a machine others are using, every figure moves with their load: the load average is printed
before and after.
"""

from __future__ import annotations

import argparse
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SPEC = """
name = "bench"
steps = {steps}
eval_every = 250
eval_targets = 300
seeds = 8

[sample]
count = {points}
seed = 0
"schedules.eps_out.initial" = {{ log_uniform = [0.3, 1.0] }}
"schedules.sigma_out.final" = {{ log_uniform = [0.02, 0.5] }}
"""


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def cpu() -> float:
    """CPU seconds of this process and of its children that have ended (the local workers)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def timed(run) -> tuple[float, float]:
    """(wall seconds, CPU seconds) of run()."""
    wall, used = time.perf_counter(), cpu()
    run()
    return time.perf_counter() - wall, cpu() - used


def bare_loop(spec, lockstep: bool) -> tuple[float, float]:
    """run_curve over the same runs in this process: one learner per point, or one per run."""
    from vmc.experiments.curves import run_curve
    from vmc.experiments.sweep_runs import PointResolver

    points = PointResolver(spec).points()

    def loop():
        for p in points:
            for seeds in ([spec.seeds] if lockstep else [(s,) for s in spec.seeds]):
                run_curve(p.config.with_seeds(seeds), steps=spec.steps, extend_at=None, eval_every=spec.eval_every,
                          eval_targets=spec.eval_targets)
    return timed(loop)


def interleaved(spec, points: int = 6, repeats: int = 2) -> tuple[float, float]:
    """CPU seconds per run of run_curve and of the sweep's run_unit on the same units, taking turns
    unit by unit, so that a change of the machine's load touches both alike."""
    from vmc.experiments.curves import run_curve
    from vmc.experiments.sweep_runs import PointResolver, make_units, run_unit

    resolver = PointResolver(spec)
    chosen = resolver.points()[:points]
    units = make_units(chosen, spec.seeds, set(), resolver.protocol)
    run_unit(units[0])  # compiled code loaded
    bare = swept = 0.0
    for _ in range(repeats):
        for unit, point in zip(units, chosen):
            started = time.process_time()
            run_curve(point.config.with_seeds(spec.seeds), steps=spec.steps, extend_at=None,
                      eval_every=spec.eval_every, eval_targets=spec.eval_targets)
            bare += time.process_time() - started
            started = time.process_time()
            run_unit(unit)
            swept += time.process_time() - started
    runs = repeats * len(units) * len(spec.seeds)
    return bare / runs, swept / runs


def sweep(spec, out: Path, **options) -> tuple[float, float]:
    from vmc.experiments.sweep import run_sweep

    def run():
        result = run_sweep(spec, out, plot=False, progress=False, log=lambda *_: None, **options)
        assert result.ran == spec.n_runs and result.counts()["ok"] == spec.n_runs, result.counts()
    return timed(run)


def killed_halfway(spec_path: Path, out: Path, runs: int) -> tuple[float, int]:
    """A real vmc sweep process (2 workers) killed with SIGKILL once half the runs are on disk, then
    the same command again: (the rerun's seconds, the runs on disk when it was killed)."""
    import pyarrow.parquet as pq

    command = [sys.executable, "-m", "vmc.cli", "sweep", str(spec_path), "--out", str(out), "--workers", "2",
               "--quiet", "--no-plot"]
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL)

    def on_disk() -> int:
        total = 0
        for part in (out / "runs").glob("*.parquet"):
            try:
                total += pq.read_metadata(part).num_rows
            except Exception:
                pass
        return total

    while proc.poll() is None and on_disk() < runs // 2:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    held = on_disk()
    started = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - started, held


def worker_start() -> float:
    """A fresh process: import vmc, make a learner, take its first compiled step (numba's cache)."""
    code = ("import time; t = time.perf_counter(); from vmc import Config, Learner, positioning_error; "
            "l = Learner(Config()); l.step(2); positioning_error(l, 4); print(time.perf_counter() - t)")
    env = dict(os.environ, VMC_THREADS="1")
    return float(subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                                env=env).stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000, help="runs (a multiple of 8; default 1000)")
    parser.add_argument("--steps", type=int, default=2000, help="learning steps per run (default 2000)")
    parser.add_argument("--no-ray", action="store_true", help="leave Ray out")
    args = parser.parse_args()
    from vmc.core.threads import one_blas_thread
    from vmc.experiments.sweep_spec import load_spec

    one_blas_thread()
    os.environ["VMC_THREADS"] = "1"  # the bare loop on one core, as one worker
    n = args.runs
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        spec_path = tmp / "bench.toml"
        spec_path.write_text(SPEC.format(steps=args.steps, points=max(1, n // 8)))
        spec = load_spec(spec_path)
        n = spec.n_runs
        print(f"{n} runs ({len(spec.points)} points x 8 seeds) of {spec.steps} steps; load average {load()}")
        print(f"a worker's start (import, first learner, numba cache): {worker_start():.2f} s")
        bare_cpu, unit_cpu = interleaved(spec)
        print(f"CPU per run, taking turns on 6 points x 8 seeds (twice): run_curve {1000 * bare_cpu:.1f} ms, "
              f"the sweep's run_unit {1000 * unit_cpu:.1f} ms ({100 * (unit_cpu / bare_cpu - 1):+.1f} %)")
        rows = []
        bare8, bare8_cpu = bare_loop(spec, lockstep=True)
        rows.append(("bare loop of run_curve, 8 seeds per learner, 1 process", bare8, bare8_cpu))
        bare1, bare1_cpu = bare_loop(spec, lockstep=False)
        rows.append(("bare loop of run_curve, 1 seed per learner, 1 process", bare1, bare1_cpu))
        one, one_cpu = sweep(spec, tmp / "one", workers=1)
        rows.append(("vmc sweep, local, 1 worker", one, one_cpu))
        two, two_cpu = sweep(spec, tmp / "two", workers=2)
        rows.append(("vmc sweep, local, 2 workers", two, two_cpu))
        ray_time = ray_init = None
        if not args.no_ray:
            import ray

            started = time.perf_counter()
            ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
            ray_init = time.perf_counter() - started
            ray_time, _ = sweep(spec, tmp / "ray", engine="ray")
            ray.shutdown()
            rows.append(("vmc sweep, Ray, local cluster of 2 CPUs", ray_time, None))
        rerun, held = killed_halfway(spec_path, tmp / "killed", n)
        same = (tmp / "killed" / "results.parquet").read_bytes() == (tmp / "two" / "results.parquet").read_bytes()
        print()
        print("| how | seconds | runs/s | CPU seconds per run |")
        print("|---|---|---|---|")
        for name, seconds, used in rows:
            per_run = "— (Ray's workers are not this process's children)" if used is None else f"{1000 * used / n:.1f} ms"
            print(f"| {name} | {seconds:.1f} | {n / seconds:.1f} | {per_run} |")
        print()
        print(f"- overhead of the sweep, 1 worker, against the bare loop (8 seeds per learner): "
              f"{100 * (one / bare8 - 1):+.1f} %")
        print(f"- lockstep: 8 seeds per learner {bare1 / bare8:.2f}x as fast as one learner per seed "
              f"({bare1_cpu / bare8_cpu:.2f}x in CPU time)")
        print(f"- 2 workers against 1: {one / two:.2f}x the throughput (target >= 1.7x); CPU per run "
              f"{two_cpu / one_cpu:.2f}x (1.00x: no parallel overhead, the 2 cores' throughput is then ~2x a quiet core's)")
        print(f"- CPU of the sweep against the bare loop (8 seeds per learner): {100 * (one_cpu / bare8_cpu - 1):+.1f} % "
              f"(1 worker), {100 * (two_cpu / bare8_cpu - 1):+.1f} % (2 workers)")
        if ray_time is not None:
            print(f"- Ray against the local engine, 2 CPUs each: {two / ray_time:.2f}x the local throughput "
                  f"(target >= 0.85x); ray.init took {ray_init:.1f} s, not counted")
        print(f"- killed with SIGKILL at {held} of {n} runs on disk: the rerun took {rerun:.1f} s, "
              f"{rerun / two:.2f}x the uninterrupted sweep's {two:.1f} s; tables equal byte for byte: {same}")
        print(f"load average after: {load()}")


if __name__ == "__main__":
    main()
