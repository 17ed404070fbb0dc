"""The book's experiment (Fig. 11.7), 8 seeds, full length: the numbers the README quotes.

Long (about a minute on a quiet 2-core machine): marked slow, run in CI.
"""

import numpy as np
import pytest

from vmc import Config, Schedules
from vmc.experiments.curves import run_curve

pytestmark = pytest.mark.slow

SEEDS = tuple(range(8))


@pytest.fixture(scope="module")
def curve():
    return run_curve(Config(seeds=SEEDS), steps=10_000, extend_at=7000, eval_every=500, eval_targets=1000)


def test_every_seed_converges_and_the_medians_meet_the_book(curve):
    e6000 = curve.at(6000)
    assert np.all(e6000[:, 1] < 0.01), e6000[:, 1]            # every seed converges
    assert np.median(e6000[:, 1]) <= 0.002
    assert np.median(e6000[:, 2]) <= 0.0005                    # two corrections: the book's ~0.0004
    assert np.median(curve.at(10_000)[:, 1]) <= 0.002
    assert all(d == -1 for d in curve.diverged_at)


def test_extension_raises_the_error_then_learning_recovers(curve):
    before = np.median(curve.at(7000, extended=False)[:, 1])
    after = np.median(curve.at(7000, extended=True)[:, 1])
    final = np.median(curve.at(10_000)[:, 1])
    assert after > 3 * before                                  # several times the error before
    assert 0.003 < after < 0.03                                # the book: about 1 % (0.007)
    assert final <= 1.5 * before


def test_without_cooperation_the_error_stays_far_higher(curve):
    nocoop = run_curve(Config(seeds=SEEDS, schedules=Schedules.from_values(sigma_out_initial=0, sigma_out_final=0)),
                       steps=10_000, extend_at=None, eval_every=10_000, eval_targets=1000)
    finite = nocoop.at(10_000)[:, 1]
    assert np.nanmedian(finite) >= 10 * np.median(curve.at(10_000)[:, 1])
