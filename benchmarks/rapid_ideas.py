"""What each rapid-learning idea gives (issue 15): median error after one correction over seeds.

    python benchmarks/rapid_ideas.py [--seeds 8] [--steps 100,300,1000] [--only NAME ...] [--out FILE]

Each idea is a Config; every run starts from the same seeds and evaluates on 1000 fresh targets
(the evaluation generators, never the training ones) after each number of steps, the way
`vmc compare` does. Prints one Markdown row per idea: the median over seeds at each step count,
the worst seed at the last, and seeds that diverged.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np

from vmc import Config, Learner, positioning_error
from vmc.beyond.rapid import RapidConfig
from vmc.io.config_file import gallery_config
from vmc.world.sensors import SensorModel


def ideas(arm: str = "arm3") -> dict[str, Config]:
    """Every idea that still has code, by the name docs/beyond-the-book.md gives it (arm: arm3,
    arm5 or a gallery arm's name, in its automatic scene)."""
    base = Config(arm=arm) if arm in ("arm3", "arm5") else gallery_config(arm)
    book = base.schedules
    previous = dict(input_knee=700, memory=True, self_model=False, replay=0)  # rapid before the self-model
    chosen = RapidConfig()

    def rapid(**changes) -> Config:
        return base.replace(rapid=dataclasses.replace(chosen, **changes))

    return {
        "default (vmc's rule)": base,
        "default, t_max 2000": base.replace(schedules=book.with_t_max(2000)),
        "head start 300 / 1500 alone": rapid(self_model=False, replay=0, memory=False),
        "previous rapid: head start 700 / 1500 + pose memory": rapid(**previous),
        "head start 300 + replay 16 (no self-model)": rapid(self_model=False, memory=False, replay=16),
        "head start 300 + replay 16 + pose memory (no self-model)": rapid(self_model=False, replay=16),
        "head start 300 + pose memory (no self-model: what the 5-joint arm gets)": rapid(self_model=False),
        "self-model, book schedules, no replay": rapid(input_knee=None, output_knee=None, replay=0),
        "self-model + head start 300, no replay": rapid(replay=0),
        "self-model + head start 300 + replay 4": rapid(replay=4),
        "chosen: self-model + head start 300 + replay 16": base.replace(rapid=chosen),
        "chosen, replay 32": rapid(replay=32),
        "chosen, head start 150": rapid(input_knee=150),
        "chosen + pose memory": rapid(memory=True),
        "chosen, no pose from a lattice neighbour (model_stuck off)": rapid(model_stuck=1e9),
        "chosen, nodes onto the model only in turn (no dirt, no drift)": rapid(model_dirty=1e9, model_drift=1e9),
        "chosen, every node onto the model every step": rapid(model_sweep=1),
        "default, 512 px cameras, centroid 1/10 px, noise 0.3 px": base.replace(
            sensors=(SensorModel(512, "centroid", 0.3),) * 2),
        "chosen, 512 px cameras, centroid 1/10 px, noise 0.3 px": base.replace(
            rapid=chosen, sensors=(SensorModel(512, "centroid", 0.3),) * 2),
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
    p.add_argument("--out", help="also write the table (Markdown) to this file")
    p.add_argument("--arm", default="arm3", help="arm3, arm5 or a gallery arm (vmc robots lists them)")
    a = p.parse_args(argv)
    steps = [int(x) for x in a.steps.split(",")]
    lines = [f"`python benchmarks/rapid_ideas.py {' '.join(argv if argv is not None else sys.argv[1:])}`", "",
             f"| idea | {' | '.join(str(s) for s in steps)} | worst seed at {steps[-1]} | diverged | s |",
             "|---" * (len(steps) + 4) + "|"]
    print("\n".join(lines), flush=True)
    for name, config in ideas(a.arm).items():
        if a.only and not any(o in name for o in a.only):
            continue
        medians, worst, diverged, secs = run(config, a.seeds, steps, a.targets)
        lines.append(f"| {name} | {' | '.join(f'{m:.4f}' for m in medians)} | {worst:.4f} | {diverged} | {secs:.0f} |")
        print(lines[-1], flush=True)
        if a.out:
            with open(a.out, "w") as f:
                f.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
