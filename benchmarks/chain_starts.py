"""How often the self-model's fit finds the arm from a random chain (vmc.beyond.chain; issue 25).

    python benchmarks/chain_starts.py [--steps 40] [--starts 10] [ARM ...]

The moves of a learner's first --steps steps (vmc's rule, seed 0: its gross and corrective moves
and where the cameras saw them) are what the fit has; each start is a random chain (the numbers
`Chain.random` draws). Two ways from there, each fitted by Levenberg-Marquardt on the moves' image
errors to the end (vmc.beyond.chain.fit, 100 steps at most):

- direct: the cameras by the direct linear transform of the random chain's hands (a camera each,
  linear), then the chain and the cameras together;
- variable projection (`vmc.beyond.chain.start`, what the learner does): the chain with affine
  cameras eliminated by linear least squares, then the cameras' perspective freed.

A start finds the arm when it predicts 200 later moves it was not fitted to within 1e-6 of the
images' spread (rms). Prints, per arm, how many starts of each way did.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from vmc import Config, Learner
from vmc.beyond import chain
from vmc.io.config_file import gallery_config


def moves(arm: str, steps: int):
    config = Config(arm=arm, seeds=(0,)) if arm in ("arm3", "arm5") else gallery_config(arm, seeds=(0,))
    learner = Learner(config)
    theta, seen = [], []
    for _ in range(steps + 100):
        learner.step(1, kernel=False)
        m = learner.last
        theta += [m.theta_gross[0], m.theta_final[0]]
        seen += [m.v_gross[0], m.v_final[0]]
    theta, seen = np.array(theta), np.array(seen)
    ok = np.isfinite(seen).all(1)
    seen = (seen - learner.w[0].mean(0)) / learner.w[0].std(0)  # the learner's normalisation
    return theta[ok], seen[ok], np.asarray(learner.world.arm.prismatic, dtype=bool)


def direct(rng, prismatic, theta, v) -> chain.Chain:
    """A random chain with the cameras of its hands by the direct linear transform."""
    c = chain.Chain.random(rng, prismatic)
    X = chain.forward(c.rot, c.shift, c.tip, c.prismatic, theta)
    Xh = np.concatenate([X, np.ones((len(X), 1))], -1)
    for k in range(2):
        p, q = v[:, 2 * k], v[:, 2 * k + 1]
        D = np.zeros((2 * len(X), 12))
        D[0::2, 0:4], D[0::2, 8:12] = Xh, -p[:, None] * Xh
        D[1::2, 4:8], D[1::2, 8:12] = Xh, -q[:, None] * Xh
        c.cams[k] = np.linalg.eigh(D.T @ D)[1][:, 0].reshape(3, 4)
    return c


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("arms", nargs="*", default=["arm3", "arm5", "panda", "ur5", "xarm7"])
    p.add_argument("--steps", type=int, default=40)
    p.add_argument("--starts", type=int, default=10)
    a = p.parse_args(argv)
    print(f"`python benchmarks/chain_starts.py {' '.join(argv if argv is not None else sys.argv[1:])}`\n")
    print(f"| arm | joints | moves fitted | direct: starts that find the arm | variable projection: starts that find it |")
    print("|---|---|---|---|---|")
    for arm in a.arms:
        theta, v, prismatic = moves(arm, a.steps)
        n = 2 * a.steps
        found = []
        for how in (direct, lambda rng, *args: chain.start(rng, *args)):
            rng, hits = np.random.default_rng(0), 0
            for _ in range(a.starts):
                c, _ = chain.fit(how(rng, prismatic, theta[:n], v[:n]), theta[:n], v[:n], 100)
                with np.errstate(all="ignore"):
                    test = np.sqrt(np.mean((c.images(theta[n:n + 200]) - v[n:n + 200]) ** 2))
                hits += bool(test < 1e-6)
            found.append(hits)
        print(f"| {arm} | {len(prismatic)} | {n} | {found[0]} of {a.starts} | {found[1]} of {a.starts} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
