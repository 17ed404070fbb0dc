"""`vmc bench`: how fast the learner runs on this machine, each figure beside its reference.

Every figure is measured in the same process as its reference, one after the other, as the best
of a few repeats (the least disturbed). In-process figures are CPU seconds of this process
(`time.process_time`; with one BLAS thread and no other threads it equals wall time on a quiet
machine, and it does not count the time a shared machine gives to other processes); the start-up
of `vmc reach --map` is the wall time of a whole process, beside `python -c "import numpy"`.
These figures take one thread (VMC_THREADS=1); the figures for networks split among threads
(vmc.model.kernel) are wall seconds, beside one network's wall seconds.
References: `vmc.model.reference.PlainLearner` (a straightforward NumPy implementation of the same rule),
the library's own NumPy rule (`Learner.step(kernel=False)`), the 3-joint arm, one network.
"""

from __future__ import annotations

import copy
import os
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from typing import Callable

import numpy as np

from ..model.config import Config
from ..model.evaluation import positioning_error
from .curves import run_curve
from ..model.learner import Learner
from ..model.reference import PlainLearner
from ..core.threads import threads

_clock = time.process_time
_wall = time.perf_counter


@contextmanager
def _environment(name: str, value: str | None):
    """The environment variable `name` set to `value` within (None: as it is)."""
    saved = os.environ.get(name)
    if value is not None:
        os.environ[name] = value
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = saved


def _curve(K: int, steps: int, clock: Callable[[], float], cls=Learner) -> tuple[float, int]:
    """(seconds by `clock`, evaluations) of a whole curve of K networks: `steps` steps, 1000
    targets every 100 steps, the learner's construction included."""
    config = Config(seeds=tuple(range(K)))
    started = clock()
    c = run_curve(config, steps=steps, extend_at=None, eval_every=100, eval_targets=1000, learner=cls(config))
    return clock() - started, len(c.step)


def _best(fn: Callable[[], object], repeats: int, clock: Callable[[], float] = _clock) -> float:
    """The shortest of `repeats` timings of fn(), in seconds."""
    best = float("inf")
    for _ in range(repeats):
        started = clock()
        fn()
        best = min(best, clock() - started)
    return best


class _NumpyRule(Learner):
    """The library's learner taking the NumPy rule (the readable reference of vmc.model.kernel)."""

    def step(self, n: int = 1, kernel: bool | None = None) -> None:
        super().step(n, kernel=False)


def _rewinder(learner: Learner) -> Callable[[], None]:
    """A function that puts `learner` back in its present state: its maps, clock, counters and
    training generators (and a redundant arm's learned Jacobians and exploration generators, and
    rapid learning's whole state)."""
    arrays = [learner.w, learner.theta, learner.A, learner.guard_count, learner.unseen_count, learner.diverged_at]
    rngs = list(learner.train_rngs)
    if learner.redundancy is not None:
        arrays.append(learner.redundancy.B)
        rngs += learner.redundancy.rngs
    saved, states, t = [a.copy() for a in arrays], [g.bit_generator.state for g in rngs], learner.t
    rapid = None if learner.rapid is None else copy.deepcopy(vars(learner.rapid))

    def rewind():
        for a, b in zip(arrays, saved):
            np.copyto(a, b)
        for g, state in zip(rngs, states):
            g.bit_generator.state = state
        learner.t = t
        if rapid is not None:
            vars(learner.rapid).update(copy.deepcopy(rapid))

    return rewind


def _interleaved(cases: dict[str, tuple], repeats: int, clock: Callable[[], float] = _clock) -> dict[str, float]:
    """Seconds per learning step of each case name -> (learner, n, kernel, per_call): n steps,
    `per_call` steps per call (None: all in one). Every repeat starts from the same state (after
    20 warm-up steps), for a compiled step gets cheaper as the neighbourhoods shrink; the cases
    take turns, repeat by repeat, so that a figure and its reference see the same moments of a
    shared machine. Each learner is left n steps on."""
    rewinds = {}
    for name, (learner, n, kernel, per_call) in cases.items():
        learner.step(20, kernel=kernel)  # warm-up: compiled code loaded, caches, first allocations
        rewinds[name] = _rewinder(learner)
    best = dict.fromkeys(cases, float("inf"))
    for _ in range(repeats):
        for name, (learner, n, kernel, per_call) in cases.items():
            rewinds[name]()
            per_call = per_call or n
            started = clock()
            for _ in range(n // per_call):
                learner.step(per_call, kernel=kernel)
            best[name] = min(best[name], (clock() - started) / n)
    return best


def _steps(learner: Learner, n: int, repeats: int, kernel: bool | None = None, per_call: int | None = None) -> float:
    """Seconds per learning step of one learner (`_interleaved` with one case)."""
    return _interleaved({"": (learner, n, kernel, per_call)}, repeats)[""]


def _process(args: list[str], repeats: int) -> float:
    """Wall seconds of a whole Python process running `args` (best of repeats)."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    return _best(lambda: subprocess.run([sys.executable, *args], check=True, env=env, capture_output=True),
                 repeats, time.perf_counter)


def measure(quick: bool = False, compile_time: bool = False) -> dict[str, float]:
    """All benchmark figures, in seconds (per step, per evaluation, per curve, per process)."""
    parallel = threads()
    with _environment("VMC_THREADS", "1"):
        r = _measure(quick, compile_time)
    r["threads"] = parallel
    if parallel > 1:
        r.update(_in_threads(quick))
    return r


def _in_threads(quick: bool) -> dict[str, float]:
    """8 networks split among threads (the environment's VMC_THREADS, or the cores),
    beside one network: wall seconds."""
    n, repeats, curve_steps = (100, 1, 200) if quick else (2000, 5, 10_000)
    r = _interleaved({"step_1_wall": (Learner(Config()), n, None, None),
                      "step_8_threads": (Learner(Config(seeds=tuple(range(8)))), n, None, None)}, repeats, _wall)
    first = _curve(1, curve_steps, _wall)[0]
    r["curve_8_threads"] = _curve(8, curve_steps, _wall)[0]
    r["curve_1_wall"] = min(first, _curve(1, curve_steps, _wall)[0])
    return r


def _measure(quick: bool, compile_time: bool) -> dict[str, float]:
    n = 100 if quick else 2000
    slow = 50 if quick else 300  # steps of the NumPy rules (10-50 times slower per step)
    repeats = 1 if quick else 3
    curve_steps = 200 if quick else 10_000
    r: dict[str, float] = {"steps": n, "slow_steps": slow, "curve_steps": curve_steps}
    plain = PlainLearner(seed=0)

    def plain_steps():
        for _ in range(slow):
            plain.step()

    plain_steps()
    r["step_plain"] = _best(plain_steps, repeats) / slow
    one, eight, five = Learner(Config()), Learner(Config(seeds=tuple(range(8)))), Learner(Config(arm="arm5"))
    # The same stretch of the schedules for all; each figure's reference among its neighbours.
    r.update(_interleaved({"step_1": (one, n, None, None), "step_8": (eight, n, None, None),
                           "step_arm5": (five, n, None, None),
                           "step_arm5_book": (Learner(Config(arm="arm5", null_space="none")), n, None, None)},
                          repeats + 2))
    r.update(_interleaved({"step_1_each": (one, slow, None, 1),
                           "step_1_numpy": (Learner(Config()), slow, False, None),
                           "step_8_numpy": (Learner(Config(seeds=tuple(range(8)))), slow, False, None),
                           "step_arm5_numpy": (Learner(Config(arm="arm5")), slow, False, None)}, repeats))

    def evaluation(learner, compiled):
        """CPU seconds of one evaluation, compiled or the NumPy positioning (VMC_KERNEL=0)."""
        with _environment("VMC_KERNEL", None if compiled else "0"):
            started = _clock()
            positioning_error(learner, 1000, corrections=2)
            return _clock() - started

    for K, learner in ((1, one), (8, eight)):
        evaluation(learner, True)
        times = [(evaluation(learner, True), evaluation(learner, False)) for _ in range(1 + 2 * repeats)]
        r[f"eval_{K}"], r[f"eval_{K}_numpy"] = (min(x) for x in zip(*times))  # taking turns, as above

    # One network's curve before and after the 8 networks' (the less disturbed of the two).
    first, r["curve_evals"] = _curve(1, curve_steps, _clock)
    r["curve_8"] = _curve(8, curve_steps, _clock)[0]
    r["curve_1"] = min(first, _curve(1, curve_steps, _clock)[0])
    r["curve_1_numpy"] = _curve(1, curve_steps, _clock, _NumpyRule)[0]
    r.update(_startup(repeats, quick, one))
    from .bench_rapid import measure_rapid

    r.update(measure_rapid(quick))
    if compile_time:
        r.update(_compile_times())
    return r


def _startup(repeats: int, quick: bool, learner: Learner) -> dict[str, float]:
    """`vmc reach --map` as a whole process, beside `python -c "import numpy"` and the same reach
    reading the map's URDF with yourdfpy (what it did before vmc.world.saved_arm)."""
    from ..io.maps import save_learner

    with tempfile.TemporaryDirectory() as folder:
        path = str(save_learner(learner, os.path.join(folder, "map.npz")))
        reach = ["-m", "vmc.cli", "reach", "--map", path, "0.3", "0", "0.1"]
        full = ["-c", "import sys; from vmc.io.maps import load_learner; "
                      "load_learner(sys.argv[1]).reach((0.3, 0, 0.1), corrections=2)", path]
        count = 1 if quick else 3
        return {"reach_process": _process(reach, count), "numpy_process": _process(["-c", "import numpy"], count),
                "reach_yourdfpy_process": _process(full, 1)}


def _compile_times() -> dict[str, float]:
    """First learning step of a fresh process with an empty numba cache (compiling) and with the
    cache filled by it (loading), 3- and 5-joint arms and a rapid learner (its loops and the
    self-model's step: vmc.beyond.rapid_kernel): wall seconds, numba's import included."""
    code = ("import time, sys; t = time.perf_counter(); from vmc.model.config import Config; from vmc.model.learner import Learner; "
            "from vmc.beyond.rapid import RapidConfig; "
            "a = Learner(Config()); b = Learner(Config(arm='arm5')); c = Learner(Config(rapid=RapidConfig())); "
            "t0 = time.perf_counter(); a.step(1); "
            "from vmc.model.evaluation import positioning_error; positioning_error(a, 10); t1 = time.perf_counter(); "
            "b.step(1); t2 = time.perf_counter(); c.step(1); print(t1 - t0, t2 - t1, time.perf_counter() - t2)")
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", NUMBA_CACHE_DIR=cache)
        for label in ("compile", "cached"):
            text = subprocess.run([sys.executable, "-c", code], check=True, env=env, capture_output=True, text=True).stdout
            out[f"{label}_arm3"], out[f"{label}_arm5"], out[f"{label}_rapid"] = map(float, text.split())
    return out


def report(r: dict[str, float]) -> str:
    us, ms = 1e6, 1e3

    def row(what, value, unit, ref, ref_name, goal=""):
        ratio = value / ref
        return f"| {what} | {value * unit:,.1f} | {ref * unit:,.1f} {ref_name} | {ratio:.2f}× | {goal} |"

    lines = [
        f"CPU time of this process (one thread, one BLAS thread) unless said, best of repeats; {r['steps']:.0f} learning steps per "
        f"compiled figure, {r['slow_steps']:.0f} per NumPy one; 3-joint arm and 7x12x4 lattice unless said",
        "",
        "| figure | library | reference (same process) | library / reference | goal |",
        "|---|---|---|---|---|",
        row("learning step, 1 network (µs per step)", r["step_1"], us, r["step_plain"],
            "plain NumPy reference (vmc.model.reference)", "≤ 0.3×"),
        row("  the same, one step per call (µs)", r["step_1_each"], us, r["step_plain"], "plain NumPy"),
        row("  the library's NumPy rule (µs)", r["step_1_numpy"], us, r["step_plain"], "plain NumPy"),
        row("learning step, 8 networks in lockstep (µs)", r["step_8"], us, r["step_1"], "1 network"),
        row("  the library's NumPy rule, 8 networks (µs)", r["step_8_numpy"], us, r["step_1_numpy"], "1 network"),
        row("learning step, 5-joint arm (µs)", r["step_arm5"], us, r["step_1"], "3-joint arm", "≤ 1.5×"),
        row("  the book's rule on the 5-joint arm, no learned null space (µs)", r["step_arm5_book"], us, r["step_1"],
            "3-joint arm"),
        row("  the library's NumPy rule, 5-joint arm (µs)", r["step_arm5_numpy"], us, r["step_1_numpy"], "3-joint arm"),
        row("evaluation, 1000 targets, 3 moves, 1 network (ms)", r["eval_1"], ms, r["eval_1_numpy"], "NumPy positioning",
            "≤ 1 ms"),
        row("  8 networks, per network (ms)", r["eval_8"] / 8, ms, r["eval_8_numpy"] / 8, "NumPy positioning", "≤ 1 ms"),
        row(f"full curve, {r['curve_steps']:.0f} steps + {r['curve_evals']:.0f} evaluations, 1 network (s)",
            r["curve_1"], 1, r["curve_1_numpy"], "NumPy rule"),
        row("  8 networks (s)", r["curve_8"], 1, r["curve_1"], "1 network", "≤ 2×"),
        row("  8 networks (s)", r["curve_8"], 1, r["curve_1_numpy"], "1 network, NumPy rule"),
    ]
    if "curve_8_threads" in r:
        lines += [
            row(f"  8 networks, {r['threads']:.0f} threads, wall (s)", r["curve_8_threads"], 1, r["curve_1_wall"],
                "1 network, wall", "≤ 2×"),
            row(f"learning step, 8 networks, {r['threads']:.0f} threads, wall (µs)", r["step_8_threads"], us,
                r["step_1_wall"], "1 network, wall"),
        ]
    if "rapid_1_early" in r:
        from .bench_rapid import rapid_rows

        lines += rapid_rows(r, row)
    lines += [
        row("`vmc reach --map` as a whole process, wall (s)", r["reach_process"], 1, r["numpy_process"],
            "`python -c 'import numpy'`", "≤ 0.5 s"),
        row("  reading the map's URDF with yourdfpy (s)", r["reach_yourdfpy_process"], 1, r["numpy_process"],
            "`python -c 'import numpy'`"),
    ]
    if "compile_arm3" in r:
        lines += [
            row("first step + evaluation of a process, empty numba cache, wall (s)", r["compile_arm3"], 1,
                r["cached_arm3"], "cache filled"),
            row("  then the 5-joint arm's first step (s)", r["compile_arm5"], 1, r["cached_arm5"], "cache filled"),
            row("  then a rapid learner's first step (s)", r["compile_rapid"], 1, r["cached_rapid"], "cache filled"),
        ]
    lines += ["", f"1 network: {1 / r['step_1']:,.0f} steps/s; 8 networks: {8 / r['step_8']:,.0f} network-steps/s; "
                  f"the plain NumPy reference: {1 / r['step_plain']:,.0f} steps/s"]
    return "\n".join(lines)


def run_bench(quick: bool = False, compile_time: bool = False, out: Callable[[str], None] = print) -> dict[str, float]:
    results = measure(quick, compile_time)
    out(report(results))
    return results
