"""What each rapid-learning idea gives (issue 15): median error after one correction over seeds.

    python benchmarks/rapid_ideas.py [--seeds 8] [--steps 100,300,1000] [--only NAME ...]

Each idea is a Config; every run starts from the same seeds and evaluates on 1000 fresh targets
(the evaluation generators, never the training ones) after each number of steps, the way
`vmc compare` does. Prints one Markdown row per idea: the median over seeds at each step count,
the worst seed at the last, and seeds that diverged.
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from vmc import Config, Learner, positioning_error
from vmc.rapid import RapidConfig


def ideas() -> dict[str, Config]:
    base = Config()
    return {
        "book": base,
        "book, t_max 2000": base.replace(schedules=base.schedules.with_t_max(2000)),
        "rapid (head start + pose memory)": base.replace(rapid=RapidConfig()),
        "rapid, head start alone": base.replace(rapid=RapidConfig(memory=False)),
        "rapid + self-model": base.replace(rapid=RapidConfig(self_model=True)),
        "rapid + self-model, no memory": base.replace(rapid=RapidConfig(self_model=True, memory=False)),
        "rapid + self-model + replay 4": base.replace(rapid=RapidConfig(self_model=True, memory=False, replay=4)),
        "rapid + self-model + replay 16": base.replace(rapid=RapidConfig(self_model=True, memory=False, replay=16)),
        "rapid + self-model + replay 16, input knee 300": base.replace(rapid=RapidConfig(
            self_model=True, memory=False, replay=16, input_knee=300)),
        "self-model, book schedules": base.replace(rapid=RapidConfig(self_model=True, memory=False,
                                                                     input_knee=None, output_knee=None)),
    }


def run(config: Config, seeds: int, steps: list[int], targets: int) -> tuple[list[float], float, int, float]:
    learner = Learner(config.replace(seeds=tuple(range(seeds))))
    medians, worst, started = [], float("nan"), time.perf_counter()
    for s in steps:
        learner.step(s - learner.t)
        e = positioning_error(learner, targets, corrections=1)[:, 1]
        medians.append(float(np.median(e)))
        worst = float(e.max())
    return medians, worst, int(learner.diverged.sum()), time.perf_counter() - started


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=8)
    p.add_argument("--steps", default="100,300,1000")
    p.add_argument("--targets", type=int, default=1000)
    p.add_argument("--only", nargs="*", help="ideas whose name contains one of these")
    a = p.parse_args(argv)
    steps = [int(x) for x in a.steps.split(",")]
    print(f"| idea | {' | '.join(str(s) for s in steps)} | worst seed at {steps[-1]} | diverged | s |")
    print("|---" * (len(steps) + 4) + "|")
    for name, config in ideas().items():
        if a.only and not any(o in name for o in a.only):
            continue
        medians, worst, diverged, secs = run(config, a.seeds, steps, a.targets)
        print(f"| {name} | {' | '.join(f'{m:.4f}' for m in medians)} | {worst:.4f} | {diverged} | {secs:.0f} |",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
