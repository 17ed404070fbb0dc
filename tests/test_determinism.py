"""The same seed gives the same run, bit for bit: with threads, twice, and beside any other seeds.

Every variant `vmc compare` knows (vmc's rule, the book's, sensor noise, fast re-learning, rapid
learning, the neural gas, rendered cameras, and combinations) runs as `vmc compare` runs it (`run_variant`), through
a change of the world, once with seeds 0-3 in 3 threads, again in 2, then seed 3 alone and seeds
0 and 3 together; each seed's errors, final state and alarms must be the same in every run. The
runs are short and the lattices small, and nothing here depends on how the threads are scheduled:
a run either is the same whatever they do, or differs (a shared generator differs at once).
"""

import dataclasses

import numpy as np
import pytest

from vmc import Config
from vmc.experiments import variants
from vmc.experiments.variants import Change, parse_variant, run_variant

NOISE = "sensor:512:centroid:0.3"
VARIANTS = [
    "default", "book", NOISE, "relearn", "gas:24", f"relearn+{NOISE}", f"gas:24+{NOISE}", f"book+relearn+{NOISE}",
    "rapid", f"rapid+relearn+{NOISE}",
    "rendered",  # pictures, a detector, redrawn targets and each arm's own pose (docs/cameras.md)
]
SEEDS = (0, 1, 2, 3)
# Who runs with whom, in how many threads: twice all four (3 and 2 threads), seed 3 alone, 0 and 3.
RUNS = [(SEEDS, "3"), (SEEDS, "2"), ((3,), "3"), ((0, 3), "2")]


def _run(token: str, seeds, threads: str, monkeypatch) -> dict:
    """seed -> (errors, w, θ, A, alarms) of one `vmc compare` run of `token` with these seeds."""
    monkeypatch.setenv("VMC_THREADS", threads)
    made = []

    class Recorded(variants.Learner):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            made.append(self)

    monkeypatch.setattr(variants, "Learner", Recorded)
    name, config = parse_variant(token, Config(seeds=seeds, lattice_shape=(3, 4, 2)))  # small: fast
    if config.relearn is not None:  # alarms within a short run: a short warm-up and history
        config = config.replace(relearn=dataclasses.replace(config.relearn, warmup=100, reference=100, window=10))
    result = run_variant(config, steps=400, change=Change("extend", 300, extension=0.6), eval_every=100,
                         dense_every=25, dense_span=50, eval_targets=40, name=name)
    learner, = made
    return {seed: (result.curve.errors[:, k], learner.w[k], learner.theta[k], learner.A[k],
                   [t for s, t in result.alarms if s == seed]) for k, seed in enumerate(seeds)}


@pytest.mark.parametrize("token", VARIANTS)
def test_a_seed_runs_the_same_whatever_runs_beside_it(token, monkeypatch):
    first = _run(token, *RUNS[0], monkeypatch)
    if "relearn" in token:  # the response path is taken, not only the detector's
        assert any(alarms for *_, alarms in first.values())
    for seeds, threads in RUNS[1:]:
        again = _run(token, seeds, threads, monkeypatch)
        for seed in seeds:
            for what, a, b in zip(("errors", "w", "theta", "A", "alarms"), first[seed], again[seed]):
                assert np.array_equal(a, b, equal_nan=True), \
                    f"{token}: seed {seed} with seeds {seeds} in {threads} threads: {what} differs"
