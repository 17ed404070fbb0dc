"""Rapid learning compiled (vmc.beyond.rapid_kernel, vmc.model.kernel's `rapid` argument) against the
NumPy code it mirrors (vmc.beyond.rapid, vmc.beyond.self_model), and a seed's run the same whatever
runs beside it.

One step from the same state agrees to rounding; a stretch with the self-model's fits in it agrees
to rounding in the maps and in what the fitted models predict (their numbers are a chain in a free
frame: the same images from different numbers); every generator is left in the same state. No
timings here (see `vmc bench`).
"""

from __future__ import annotations

import numpy as np
import pytest

from vmc import Config, Learner, positioning_error
from vmc.beyond import chain
from vmc.beyond.rapid import RapidConfig

pytest.importorskip("numba")


def _twins(config: Config, warm: int) -> tuple[Learner, Learner]:
    a, b = Learner(config), Learner(config)
    a.step(warm, kernel=False)
    b.step(warm, kernel=False)
    return a, b


def _close(x, y, rtol, name):
    np.testing.assert_allclose(y, x, rtol=0, atol=rtol * np.nanmax(np.abs(x)), err_msg=name)


def _assert_agree(a: Learner, b: Learner, rtol: float, history: bool = True) -> None:
    """The maps, the self-models' state and predictions, the generators; with history, also the
    moves remembered (over a stretch a near tie of two nodes' distances can pick another winner by
    rounding, and that move differs, though the maps then agree again: the models pull every node
    onto the same images)."""
    for name in ("w", "theta", "A"):
        _close(getattr(a, name), getattr(b, name), rtol, name)
    ra, rb = a.rapid, b.rapid
    for name in ("trusted", "has_model", "checked", "moves_count", "next_fit", "stale", "model_since"):
        assert getattr(ra, name).tolist() == getattr(rb, name).tolist(), name
    remembered = (("moves_theta", None), ("moves_v", None), ("misses", None), ("model_errors", "misses"))
    for name, scale in (remembered if history else ()) + (("targets", None), ("noise", 1.0)):
        x, y = getattr(ra, name), getattr(rb, name)
        assert np.array_equal(np.isnan(x), np.isnan(y)), name
        size = np.nanmax(np.abs(getattr(ra, scale))) if isinstance(scale, str) else scale
        x, y = np.nan_to_num(x), np.nan_to_num(y)
        if size is None:
            _close(x, y, rtol, name)
        else:
            np.testing.assert_allclose(y, x, rtol=0, atol=rtol * size, err_msg=name)
    assert ra.restarts == rb.restarts
    for ga, gb in zip(ra.replay_rngs + ra.model_rngs + a.train_rngs, rb.replay_rngs + rb.model_rngs + b.train_rngs):
        assert ga.bit_generator.state == gb.bit_generator.state
    # What the models predict, at poses around the nodes' (their numbers are free up to the gauge).
    prismatic = np.asarray(a.world.arm.prismatic)
    rng = np.random.default_rng(0)
    for k in np.flatnonzero(ra.has_model):
        poses = a.theta[k] + rng.normal(0, 0.05, a.theta[k].shape)
        _close(ra.chain(k, prismatic).images(poses), rb.chain(k, prismatic).images(poses), rtol, f"model {k}")


@pytest.mark.parametrize("arm", ["arm3", "arm5"])
def test_one_rapid_step_agrees_with_the_numpy_code(arm):
    """From a state with trusted models (60 NumPy steps), one compiled step: replays, the check,
    the moves remembered, the nodes projected (`learn` and `learn_redundant`)."""
    a, b = _twins(Config(arm=arm, seeds=(0, 1), rapid=RapidConfig()), warm=60)
    assert a.rapid.trusted.all() and b.kernel_reason is None
    a.step(1, kernel=False)
    b.step(1, kernel=True)
    # The projection's pseudo-inverse has a condition number up to 1e6 (its ridge): 1e-16 × 1e6 × a few.
    _assert_agree(a, b, 1e-9)
    for name in ("dirty", "drift"):
        _close(getattr(a.rapid, name), getattr(b.rapid, name), 1e-12, name)


def test_a_stretch_with_the_fits_agrees_with_the_numpy_code():
    """From the fifth step on, 250 steps: the first fits (from random chains), the refits, trust,
    the full projections after each refit, and the knee schedules' head start, compiled and not."""
    a, b = _twins(Config(seeds=(0, 1, 2), rapid=RapidConfig()), warm=5)
    a.step(250, kernel=False)
    b.step(250, kernel=True)
    assert a.rapid.has_model.all() and a.rapid.trusted.all()
    _assert_agree(a, b, 1e-9, history=False)
    np.testing.assert_allclose(positioning_error(b, 500), positioning_error(a, 500), rtol=1e-8)


def test_a_change_is_noticed_alike_compiled_and_not_in_threads(monkeypatch):
    """The extension after 80 steps: every network's model misses the first move after it and
    starts afresh at the same step compiled (networks split among threads) as in NumPy; restarts
    are listed in the same order."""
    monkeypatch.setenv("VMC_THREADS", "3")
    a, b = _twins(Config(seeds=(0, 1, 2, 3), rapid=RapidConfig()), warm=80)
    for learner, kernel in ((a, False), (b, True)):
        learner.extend_last_segment(0.05)
        learner.step(60, kernel=kernel)
    assert a.rapid.restarts == b.rapid.restarts == [(k, 80) for k in range(4)]
    _assert_agree(a, b, 1e-9, history=False)


@pytest.mark.parametrize("kernel", [True, False], ids=["compiled", "numpy"])
@pytest.mark.parametrize("arm", ["arm3", "arm5"])
def test_a_seed_learns_the_same_alone_and_beside_others(monkeypatch, kernel, arm):
    """Seed 3 trained alone, and beside other seeds (before it, after it, in one thread or split among
    threads), is the same network bit for bit: its maps, its self-model, its replays, its generators
    and its evaluation (rapid learning draws every random number from the seed's own generators)."""
    def run(seeds, threads):
        monkeypatch.setenv("VMC_THREADS", threads)
        learner = Learner(Config(arm=arm, seeds=seeds, rapid=RapidConfig()))
        learner.step(150, kernel=kernel)
        return learner, seeds.index(3)

    alone, _ = run((3,), "1")
    errors = positioning_error(alone, 300)[0]
    for seeds, threads in (((2, 3, 4), "1"), ((2, 3, 4), "3"), ((3, 5), "2")):
        other, j = run(seeds, threads)
        for name in ("w", "theta", "A", "guard_count", "unseen_count"):
            assert np.array_equal(getattr(alone, name)[0], getattr(other, name)[j]), name
        for name in ("rot", "shift", "tip", "cams", "noise", "moves_theta", "moves_v", "targets", "model_errors",
                     "misses", "dirty", "drift", "trusted", "moves_count", "next_fit"):
            assert np.array_equal(getattr(alone.rapid, name)[0], getattr(other.rapid, name)[j], equal_nan=True), name
        for gens in ("replay_rngs", "model_rngs"):
            assert getattr(alone.rapid, gens)[0].bit_generator.state == getattr(other.rapid, gens)[j].bit_generator.state
        assert np.array_equal(positioning_error(other, 300)[j], errors)


def test_the_kernel_covers_rapid_learning_but_not_the_pose_memory():
    assert Learner(Config(rapid=RapidConfig())).kernel_reason is None
    assert Learner(Config(arm="arm5", rapid=RapidConfig())).kernel_reason is None
    reason = Learner(Config(rapid=RapidConfig(memory=True))).kernel_reason
    assert reason is not None and "pose memory" in reason
    learner = Learner(Config(rapid=RapidConfig(self_model=False), seeds=(0,)))
    assert learner.kernel_reason is not None
    learner.step(5)  # the NumPy rule, then
    assert learner.t == 5


def test_the_compiled_inverse_and_chain_are_numpys():
    """The compiled chain's hand and Jacobian, the cameras' images and the metric pseudo-inverse
    (L ≤ 4 and L > 4) against vmc.beyond.chain and vmc.beyond.self_model.inverse."""
    from vmc.beyond import rapid_kernel as rk
    from vmc.beyond.self_model import inverse

    rng = np.random.default_rng(4)
    for L, prismatic in ((3, [False] * 3), (4, [False, True, False, False]), (7, [False] * 7)):
        c = chain.Chain.random(rng, np.array(prismatic))
        c.cams = rng.standard_normal((2, 3, 4))
        c.cams[:, 2, 3] = 10.0
        theta = rng.normal(size=L)
        X, dX = chain.forward(c.rot, c.shift, c.tip, c.prismatic, theta, derivatives=True)
        image, dimage = chain.project(c.cams, X, derivatives=True)
        out = [np.empty(3), np.empty((3, L)), np.empty((L, 3)), np.empty((L, 3)), np.empty((3, 3)), np.empty((3, 3)),
               np.empty(3), np.empty(3)]
        rk._forward(c.rot, c.shift, c.tip, np.asarray(prismatic, dtype=float), theta, *out, True)
        np.testing.assert_allclose(out[0], X, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(out[1], dX, rtol=1e-12, atol=1e-12)
        im, dim = np.empty(4), np.empty((4, 3))
        rk._project(c.cams, out[0], im, dim, True)
        np.testing.assert_allclose(im, image, rtol=1e-12)
        np.testing.assert_allclose(dim, dimage, rtol=1e-11, atol=1e-12)
        J, metric = dimage @ dX, rng.uniform(0.5, 2.0, 4)
        Jp = np.empty((L, 4))
        assert rk._inverse(J, metric, 1e-6, Jp, rk._scratch(L))
        # (the ridge bounds the condition number by 1/floor = 1e6: agreement to 1e-16 × 1e6)
        np.testing.assert_allclose(Jp, inverse(J, metric), rtol=0, atol=1e-9 * np.abs(Jp).max())
