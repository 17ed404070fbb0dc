"""`vmc bench`: how fast the learner runs on this machine, against a plain NumPy reference.

Every figure is measured in the same process, one after the other, best of a few repeats where a
measurement is short (timings on a shared machine are noisy; the minimum is the least disturbed).
"""

from __future__ import annotations

import time
from typing import Callable

from .config import Config
from .evaluation import positioning_error
from .experiments import run_curve
from .learner import Learner
from .reference import PlainLearner


def _best(fn: Callable[[], object], repeats: int, clock: Callable[[], float] = time.perf_counter) -> float:
    """The shortest of `repeats` timings of fn(), in seconds (of `clock`: wall time, or time.process_time)."""
    best = float("inf")
    for _ in range(repeats):
        started = clock()
        fn()
        best = min(best, clock() - started)
    return best


def measure(quick: bool = False) -> dict[str, float]:
    """All benchmark figures, in seconds (per step, per evaluation, per curve)."""
    n_steps = 100 if quick else 2000
    repeats = 1 if quick else 3
    curve_steps = 200 if quick else 10_000
    results: dict[str, float] = {"steps": n_steps, "curve_steps": curve_steps}
    learners = {K: Learner(Config(seeds=tuple(range(K)))) for K in (1, 8)}
    for K, learner in learners.items():
        learner.step(50)  # warm-up: caches, first allocations
        results[f"step_{K}"] = _best(lambda: learner.step(n_steps), repeats) / n_steps
    plain = PlainLearner(seed=0)
    for _ in range(50):
        plain.step()

    def plain_steps():
        for _ in range(n_steps):
            plain.step()

    results["step_plain"] = _best(plain_steps, repeats) / n_steps
    for K, learner in learners.items():
        results[f"eval_{K}"] = _best(lambda: positioning_error(learner, 1000, corrections=2), 1 + 2 * repeats)
    for K in (1, 8):
        curve = run_curve(Config(seeds=tuple(range(K))), steps=curve_steps, extend_at=None, eval_every=100,
                          eval_targets=1000)
        results[f"curve_{K}"] = curve.seconds
        results["curve_evals"] = len(curve.step)
    return results


def report(r: dict[str, float]) -> str:
    us = 1e6
    lines = [
        f"learning ({r['steps']:.0f} steps, best of repeats; 3-joint arm, 7x12x4 lattice)",
        f"  1 network : {1 / r['step_1']:8.0f} steps/s            {r['step_1'] * us:7.1f} µs per step",
        f"  8 networks: {1 / r['step_8']:8.0f} lockstep steps/s   {8 / r['step_8']:8.0f} network-steps/s total, "
        f"{r['step_8'] * us / 8:6.1f} µs per network-step ({r['step_8'] / r['step_1']:.2f}x the time of one)",
        f"  plain NumPy reference (vmc.reference.PlainLearner, 1 network): {r['step_plain'] * us:7.1f} µs per step "
        f"(library / reference: {r['step_1'] / r['step_plain']:.2f})",
        "evaluation (1000 targets, gross move + 2 corrections)",
        f"  1 network : {r['eval_1'] * 1e3:7.2f} ms",
        f"  8 networks: {r['eval_8'] * 1e3:7.2f} ms ({r['eval_8'] / r['eval_1']:.2f}x the time of one)",
        f"full curve ({r['curve_steps']:.0f} steps, {r['curve_evals']:.0f} evaluations of 1000 targets)",
        f"  1 network : {r['curve_1']:7.2f} s",
        f"  8 seeds   : {r['curve_8']:7.2f} s ({r['curve_8'] / r['curve_1']:.2f}x the time of one)",
    ]
    return "\n".join(lines)


def run_bench(quick: bool = False, out: Callable[[str], None] = print) -> dict[str, float]:
    results = measure(quick)
    out(report(results))
    return results


def run_joints_bench(quick: bool = False, out: Callable[[str], None] = print) -> list[dict]:
    """`vmc bench --joints`: per-step cost over 3…12-joint chains (vmc.bench_joints)."""
    from .bench_joints import measure_joints, report_joints

    rows = measure_joints(quick)
    out(report_joints(rows))
    return rows
