"""`vmc bench`'s rapid-learning rows: a rapid step (vmc.beyond.rapid, compiled) beside the compiled default step.

Each figure is taken as `vmc.experiments.bench` takes its own: CPU seconds of this process in one
thread, the best of a few repeats, each repeat from the same state (rapid learning's own state
included: its self-models, rings and generators), the figure and its reference taking turns.
A rapid step's cost changes as learning goes on: its first thousand steps fit the self-model a
few dozen times and move most nodes onto it every step; later the fits are rare and a step moves
some 10-30 nodes. So there are two stretches, from step 20 and from step 5000, each beside the
default rule over the same steps. "The first 10 000 steps" is a fresh learner's whole start, its
construction and every fit included: the rate the app's learner process can reach with rapid
learning on (it steps one network through the same `Learner`).
"""

from __future__ import annotations

import time

from ..beyond.rapid import RapidConfig
from ..model.config import Config
from ..model.learner import Learner
from .bench import _NumpyRule, _interleaved

_clock = time.process_time


def measure_rapid(quick: bool = False) -> dict[str, float]:
    """The rapid rows' figures (seconds per step, or per run)."""
    n, slow, late, first = (100, 30, 300, 1000) if quick else (2000, 300, 5000, 10_000)
    repeats = 1 if quick else 3
    rapid = Config(rapid=RapidConfig())
    r: dict[str, float] = {"rapid_steps": n, "rapid_slow_steps": slow, "rapid_late_at": late, "rapid_first": first}
    r.update({f"{name}_early": value for name, value in _interleaved(
        {"rapid_1": (Learner(rapid), n, None, None), "rapid_ref": (Learner(Config()), n, None, None),
         "rapid_8": (Learner(rapid.replace(seeds=tuple(range(8)))), n, None, None),
         "rapid_arm5": (Learner(rapid.replace(arm="arm5")), n, None, None),
         "rapid_arm5_ref": (Learner(Config(arm="arm5")), n, None, None)}, repeats).items()})
    on, off = Learner(rapid), Learner(Config())
    on.step(late - 20)
    off.step(late - 20)
    r.update({f"{name}_late": value for name, value in _interleaved(
        {"rapid_1": (on, n, None, None), "rapid_ref": (off, n, None, None)}, repeats).items()})
    r.update(_interleaved({"rapid_numpy": (_NumpyRule(rapid), slow, False, None),
                           "rapid_compiled": (Learner(rapid), slow, None, None)}, repeats))
    for name, config in (("rapid_run", rapid), ("default_run", Config())):
        started = _clock()
        Learner(config).step(first)
        r[name] = _clock() - started
    return r


def rapid_rows(r: dict[str, float], row) -> list[str]:
    """The report's rows for the figures of `measure_rapid` (row: vmc.experiments.bench's)."""
    us = 1e6
    n, late = r["rapid_steps"], r["rapid_late_at"]
    return [
        row(f"rapid learning step, 1 network, steps 20-{20 + n:.0f} (µs)", r["rapid_1_early"], us,
            r["rapid_ref_early"], "vmc's rule, the same steps", "≤ 10×"),
        row(f"  steps {late:.0f}-{late + n:.0f} (µs)", r["rapid_1_late"], us, r["rapid_ref_late"],
            "vmc's rule, the same steps", "≤ 10×"),
        row("  8 networks, per network (µs)", r["rapid_8_early"] / 8, us, r["rapid_1_early"], "1 network"),
        row("  5-joint arm (µs)", r["rapid_arm5_early"], us, r["rapid_arm5_ref_early"], "vmc's rule, 5 joints"),
        row(f"  the NumPy rule, steps 20-{20 + r['rapid_slow_steps']:.0f} (µs)", r["rapid_numpy"], us,
            r["rapid_compiled"], "compiled, the same steps"),
        row(f"rapid learning, a fresh learner's first {r['rapid_first']:.0f} steps (steps/s)",
            r["rapid_first"] / r["rapid_run"], 1, r["rapid_first"] / r["default_run"], "vmc's rule", "≥ 10 000"),
    ]
