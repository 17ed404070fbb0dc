"""The error floor of the lattice: what the positioning error would be if every node's output map
were exact, beside what learning reached.

A trained learner keeps its input map w_r. Each node then gets the θ_r that puts the end effector
where the cameras see w_r (Gauss-Newton on the true forward map, from the learned θ_r, so on the
learned branch; least squares where w_r lies off the images of 3-D points) and A_r = J(θ_r)⁺, the
pseudo-inverse of the true image Jacobian (for a redundant arm the least joint change, the book's
eq. 11.21). Both use ground truth (the arm and the cameras), which is what this is for: a measure
of the map's form, never learning. What remains is the error of a locally linear map read at the
winner's node: the floor of this lattice and geometry.

    python benchmarks/exact_map_floor.py [--arm arm3] [--seeds 8] [--steps 6000] [--targets 1000]

Prints, per number of corrections, the median [min, max] over the seeds of the learned and of the
exact map's error (length units; the work space is 0.7 long), and their ratio.
"""
from __future__ import annotations

import argparse

import numpy as np

from vmc import Config, Learner, positioning_error

_H = 1e-6  # central-difference step of the Jacobians (radians or length units)
# Singular values of J below this fraction of the largest are left out of J⁺: the images of 3-D
# points span 3 of the 4 image dimensions, so a redundant arm's J (4 × 5) has a 4th near zero.
_RCOND = 1e-6


def image_jacobians(world, theta: np.ndarray) -> np.ndarray:
    """∂v/∂θ (..., 4, L) of the true forward map at theta (..., L), by central differences."""
    L = theta.shape[-1]
    J = np.empty(theta.shape[:-1] + (4, L))
    for j in range(L):
        step = np.zeros(L)
        step[j] = _H
        J[..., j] = (world.move(theta + step) - world.move(theta - step)) / (2 * _H)
    return J


def exact_output_maps(learner: Learner, iterations: int = 30) -> tuple[np.ndarray, np.ndarray, int]:
    """(θ (K, N, L), A (K, N, L, 4), nodes left as learned) of exact output maps at the learned
    w_r. Nodes whose image cannot be reached as seen (unseen moves, no convergence) keep theirs."""
    world = learner.world
    w, theta = learner.w, learner.theta.copy()
    for _ in range(iterations):
        residual = w - world.move(theta)
        ok = np.all(np.isfinite(residual), axis=-1)
        J = image_jacobians(world, theta)
        ok &= np.all(np.isfinite(J), axis=(-2, -1))
        step = np.zeros_like(theta)
        step[ok] = (np.linalg.pinv(J[ok], rcond=_RCOND) @ residual[ok][..., None])[..., 0]
        theta += step
        if np.max(np.abs(step)) < 1e-12:
            break
    J = image_jacobians(world, theta)
    bad = ~(np.all(np.isfinite(J), axis=(-2, -1)) & np.all(np.isfinite(world.move(theta)), axis=-1))
    theta[bad] = learner.theta[bad]
    A = learner.A.copy()
    A[~bad] = np.linalg.pinv(J[~bad], rcond=_RCOND)
    return theta, A, int(bad.sum())


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--arm", default="arm3")
    p.add_argument("--seeds", type=int, default=8)
    p.add_argument("--steps", type=int, default=6000)
    p.add_argument("--targets", type=int, default=1000)
    a = p.parse_args(argv)
    learner = Learner(Config(arm=a.arm, seeds=tuple(range(a.seeds))))
    learner.step(a.steps)
    targets = np.stack([learner.config.workspace.sample(rng, a.targets) for rng in learner.eval_rngs])
    learned = positioning_error(learner, targets=targets)
    learner.theta[:], learner.A[:], kept = exact_output_maps(learner)
    exact = positioning_error(learner, targets=targets)
    print(f"{a.arm}, {a.seeds} seeds, {a.steps} steps, lattice {'x'.join(map(str, learner.config.lattice_shape))}, "
          f"{a.targets} targets; {kept} of {learner.K * learner.N} nodes kept as learned (image not reached)")
    print("| after | learned map | exact output maps at the learned w_r | learned / exact |")
    print("|---|---|---|---|")
    for c, name in enumerate(("the gross move", "1 correction", "2 corrections")):
        row = [f"{np.median(e[:, c]):.5f} [{e[:, c].min():.5f}, {e[:, c].max():.5f}]" for e in (learned, exact)]
        print(f"| {name} | {row[0]} | {row[1]} | {np.median(learned[:, c]) / np.median(exact[:, c]):.2f}× |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
