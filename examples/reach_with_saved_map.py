"""Reach with a saved map: train, save the learned map to a file, load it elsewhere and reach.

What it shows:
- training one network with the driver (`vmc.experiments.protocol.Driver`, a plan without evaluations);
- `vmc.io.maps.save_learner` / `load_learner`: one `.npz` file holds the configuration, the
  arm and the learned w_r, θ_r, A_r; the loaded learner goes on exactly where the saved one was;
- `Learner.reach`: the gross move and the corrective moves for a target, with learning off, and
  the error after each move (the 3-D target is used only to make its camera image and to score).

    python examples/reach_with_saved_map.py --steps 6000 --map arm3.npz
"""

from __future__ import annotations

import argparse

import numpy as np

from vmc import Config, Learner
from vmc.io.maps import load_learner, save_learner
from vmc.experiments.protocol import Driver, Plan

TARGETS = np.array([[0.3, 0.0, 0.1], [0.15, -0.3, 0.05], [0.45, 0.3, 0.2]])


def main(steps: int = 6000, map_path: str = "arm3.npz", corrections: int = 2,
         lattice: tuple[int, int, int] = (7, 12, 4), quiet: bool = False) -> list[dict]:
    """Train arm3 for `steps` steps, save the map to `map_path`, load it and reach TARGETS.

    Returns one `Learner.reach` result per target (thetas, positions, errors after each move).
    """
    learner = Learner(Config(arm="arm3", seeds=(0,), lattice_shape=lattice))
    Driver(learner, Plan(steps, eval_every=None)).run()
    written = save_learner(learner, map_path)

    loaded = load_learner(written)  # what another program (or `vmc reach --map`) does
    assert loaded.t == learner.t and np.array_equal(loaded.A, learner.A)
    results = []
    for target in TARGETS:
        r = loaded.reach(target, corrections=corrections)
        results.append(r)
        if not quiet:
            errors = ", ".join(f"{e:.5f}" for e in r["errors"])
            print(f"target {target.tolist()}: winner node {r['winner']}, error after each move {errors}")
    if not quiet:
        print(f"map {written} ({loaded.t} learning steps)")
    return results


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=6000)
    parser.add_argument("--map", default="arm3.npz")
    parser.add_argument("--corrections", type=int, default=2)
    args = parser.parse_args()
    main(args.steps, args.map, args.corrections)
