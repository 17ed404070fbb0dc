"""Learn and plot a learning curve: the book's Fig. 11.7 in a few lines.

What it shows:
- a `Config` with several seeds, trained in lockstep (one network per seed);
- the book's protocol as a plan of the one training driver (`vmc.experiments.protocol.Plan.book`): learn,
  measure the positioning error every `eval_every` steps on fresh targets with learning off,
  lengthen the last segment after `extend_at` steps and measure just before and after;
- a `progress` hook, the summary table, and the picture (`vmc.experiments.plots.plot_curve`).

    python examples/learn_curve.py --steps 10000 --seeds 4 --out curve.png

The same as `vmc curve --seeds 4 --out DIR`, written out.
"""

from __future__ import annotations

import argparse
import sys

from vmc import Config
from vmc.experiments.curves import run_curve
from vmc.experiments.plots import plot_curve


def main(steps: int = 10_000, seeds: int = 4, extend_at: int | None = 7000, eval_every: int = 100,
         eval_targets: int = 1000, out: str = "curve.png", lattice: tuple[int, int, int] = (7, 12, 4),
         quiet: bool = False):
    """Train `seeds` networks of the 3-joint arm for `steps` steps; write the curve to `out` (PNG).

    Returns the `vmc.experiments.curves.Curve` (steps, errors (E, seeds, 3) after 0, 1, 2 corrections).
    """
    config = Config(arm="arm3", seeds=tuple(range(seeds)), lattice_shape=lattice)
    if extend_at is not None and extend_at > steps:
        extend_at = None  # a short run: no extension

    def progress(t: int, total: int) -> None:
        if not quiet and t % 1000 == 0:
            print(f"  step {t} of {total}", file=sys.stderr)

    curve = run_curve(config, steps=steps, extend_at=extend_at, eval_every=eval_every,
                      eval_targets=eval_targets, progress=progress)
    if not quiet:
        print(curve.summary())
    plot_curve(curve, out, title=f"arm3: positioning error, {seeds} seed(s)")
    if not quiet:
        print(f"wrote {out}")
    return curve


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--extend-at", type=int, default=7000, help="0: never")
    parser.add_argument("--out", default="curve.png")
    args = parser.parse_args()
    main(args.steps, args.seeds, args.extend_at or None, out=args.out)
