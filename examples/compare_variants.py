"""Compare variants: vmc's rule, the book's literal rule and fast re-learning, around an extension.

What it shows:
- variants as tokens (`vmc.experiments.variants.parse_variant`): "default" (vmc's rule), "book" (the literal
  text, `Config.book()`), "relearn" (fast re-learning after a change the cameras notice), ...;
- one change of the world at a step (`Change`, a `vmc.experiments.protocol.Event`), measured densely after it;
- `recovery`: how many steps each variant needs to come back within 1.5× its error before.

    python examples/compare_variants.py --steps 10000 --change-at 7000 --seeds 4

The command-line equivalent: `vmc compare default book relearn --change extend --out DIR`.
"""

from __future__ import annotations

import argparse

import numpy as np

from vmc import Config
from vmc.experiments.variants import Change, parse_variant, recovery, run_variant


def main(steps: int = 10_000, change_at: int = 7000, seeds: int = 4, variants=("default", "book", "relearn"),
         lattice: tuple[int, int, int] = (7, 12, 4), eval_targets: int = 1000, quiet: bool = False) -> dict:
    """Run each variant with the last segment lengthened after `change_at` steps.

    Returns {variant: (median error before, right after, at the end, median steps to recover)}
    (errors after one correction; steps NaN if not back within 1.5× during the run).
    """
    base = Config(seeds=tuple(range(seeds)), lattice_shape=lattice)
    rows = {}
    for token in variants:
        name, config = parse_variant(token, base)
        result = run_variant(config, steps, Change("extend", change_at), eval_targets=eval_targets, name=name)
        rec = recovery(result.curve)
        rows[name] = (float(np.median(rec.before)), float(np.median(rec.after)), float(np.median(rec.final)),
                      rec.median_steps)
    if not quiet:
        print(f"{'variant':>10}  {'before':>9}  {'after':>9}  {'final':>9}  steps to recover")
        for name, (before, after, final, back) in rows.items():
            print(f"{name:>10}  {before:9.5f}  {after:9.5f}  {final:9.5f}  {back:g}")
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--change-at", type=int, default=7000)
    parser.add_argument("--seeds", type=int, default=4)
    args = parser.parse_args()
    main(args.steps, args.change_at, args.seeds)
