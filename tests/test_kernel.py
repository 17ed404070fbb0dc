"""The compiled kernel (vmc.model.kernel) against the NumPy rule it mirrors (vmc.model.learner.Learner._step).

One step from the same state agrees to rounding; generators, counters and the divergence guard
behave the same; evaluations agree; whole runs converge alike. No timings here (see `vmc bench`).
"""

from __future__ import annotations

import numpy as np
import pytest

from vmc.model.config import Config, GasConfig, Schedule, Schedules
from vmc.model.evaluation import positioning_error
from vmc.experiments.curves import run_curve
from vmc.model.learner import Learner

pytest.importorskip("numba")

SMALL = (4, 3, 2)


def _twins(config: Config, warm: int = 60) -> tuple[Learner, Learner]:
    """Two learners in the same state after `warm` NumPy steps."""
    a, b = Learner(config), Learner(config)
    a.step(warm, kernel=False)
    b.step(warm, kernel=False)
    return a, b


def _assert_same_state(a: Learner, b: Learner, rtol: float = 1e-12) -> None:
    for name in ("w", "theta", "A"):
        x, y = getattr(a, name), getattr(b, name)
        np.testing.assert_allclose(y, x, rtol=0, atol=rtol * np.abs(x).max(), err_msg=name)
    if a.redundancy is not None:
        np.testing.assert_allclose(b.redundancy.B, a.redundancy.B, rtol=0, atol=rtol * np.abs(a.redundancy.B).max())
    assert a.t == b.t
    for name in ("guard_count", "unseen_count", "diverged_at"):
        assert getattr(a, name).tolist() == getattr(b, name).tolist(), name


def _assert_same_movement(a: Learner, b: Learner, rtol: float = 1e-12) -> None:
    assert a.last.winner.tolist() == b.last.winner.tolist()
    for name in ("target", "u", "theta_gross", "v_gross", "theta_final", "v_final"):
        np.testing.assert_allclose(getattr(b.last, name), getattr(a.last, name), rtol=rtol, atol=1e-14, err_msg=name)


def _constant(name, value):
    return Schedule(value, value, 10_000, name)


@pytest.mark.parametrize("config", [
    Config(seeds=(0, 1)),
    Config.book(seeds=(3,)),
    Config(seeds=(2,), max_theta_step=0.01),  # the trust region scales steps down
    Config(seeds=(5,), schedules=Schedules(sigma_out=_constant("sigma_out", 0.0), sigma=_constant("sigma", 0.0))),
    Config(arm="arm5", seeds=(0, 1)),
    Config(arm="arm5", seeds=(4,), midrange_gain=0.3),
    Config(arm="arm5", seeds=(6,), null_space="none"),
], ids=["default", "book", "trust-region", "no-cooperation", "arm5", "arm5-midrange", "arm5-book-rule"])
def test_one_step_agrees_with_the_numpy_rule(config):
    a, b = _twins(config.replace(lattice_shape=SMALL) if config.arm == "arm3" else config)
    a.step(1, kernel=False)
    b.step(1, kernel=True)
    _assert_same_state(a, b)
    _assert_same_movement(a, b)
    if a.redundancy is not None:
        np.testing.assert_allclose(b.redundancy.last_projector, a.redundancy.last_projector, atol=1e-12)


@pytest.mark.parametrize("arm", ["arm3", "arm5"])
def test_late_steps_leave_out_only_negligible_updates(arm):
    """Late in the schedules most nodes' weights are below 2^-53 (or subnormal): the kernel skips them."""
    a, b = _twins(Config(arm=arm, seeds=(1,)), warm=30)
    a.t = b.t = 8000  # σ' ≈ 0.1: far nodes' weights underflow towards 0
    a.step(3, kernel=False)
    b.step(3, kernel=True)
    _assert_same_state(a, b)
    _assert_same_movement(a, b)


def test_many_steps_draw_the_same_targets_and_leave_the_generators_alike():
    a, b = _twins(Config(seeds=(0, 1, 2), lattice_shape=SMALL), warm=5)
    a.step(20, kernel=False)
    b.step(20, kernel=True)
    assert a.t == b.t == 25
    for ga, gb in zip(a.train_rngs + a.eval_rngs, b.train_rngs + b.eval_rngs):
        assert ga.bit_generator.state == gb.bit_generator.state
    _assert_same_state(a, b, rtol=1e-10)  # 20 steps of rounding
    _assert_same_movement(a, b, rtol=1e-10)


def test_exploration_draws_alike_on_the_redundant_arm():
    a, b = _twins(Config(arm="arm5", seeds=(1,)), warm=40)
    a.step(3, kernel=False)
    b.step(3, kernel=True)
    assert [g.bit_generator.state for g in a.redundancy.rngs] == [g.bit_generator.state for g in b.redundancy.rngs]
    _assert_same_state(a, b, rtol=1e-10)


def test_learn_at_agrees():
    a, b = _twins(Config(seeds=(0, 1), lattice_shape=SMALL))
    a._step(np.array([[0.3, 0.0, 0.1]] * 2))  # the NumPy rule with a placed target
    b.learn_at((0.3, 0.0, 0.1))
    _assert_same_state(a, b)
    np.testing.assert_allclose(b.last.target, [[0.3, 0.0, 0.1]] * 2)


def test_guard_and_divergence_agree():
    """|Δv| below the guard keeps A (counted); an exploding A diverges that network only."""
    a, b = _twins(Config(seeds=(0, 1), lattice_shape=SMALL, min_delta_v=1.0))  # every |Δv| fails the guard
    a.step(2, kernel=False)
    b.step(2, kernel=True)
    assert b.guard_count.tolist() == a.guard_count.tolist() and min(b.guard_count) > 0
    _assert_same_state(a, b)
    a, b = _twins(Config(seeds=(0, 1), lattice_shape=SMALL))
    for x in (a, b):
        x.A[1] *= 1e12  # network 1 explodes on its next step
    a.step(3, kernel=False)
    b.step(3, kernel=True)
    assert b.diverged_at.tolist() == a.diverged_at.tolist() == [-1, 60]
    _assert_same_state(a, b)


@pytest.mark.parametrize("arm, K", [("arm3", 5), ("arm5", 3)])
def test_networks_split_among_threads_learn_bit_for_bit_as_in_one(monkeypatch, arm, K):
    """VMC_THREADS=3 splits K networks into parts (uneven for 5), each learning in its own thread;
    states, counters, the last movement and the evaluation are those of one thread exactly.

    What is asserted of the split is the work itself (which parts were learned, adding up to every
    network each time), never which or how many pool threads happened to run them."""
    import vmc.model.kernel as kernel

    calls = {"1": [], "3": []}
    phase = ["1"]
    original = kernel.learn_redundant if arm == "arm5" else kernel.learn
    monkeypatch.setattr(kernel, original.__name__, lambda *a: (calls[phase[0]].append(a[0].shape[0]), original(*a))[1])
    learners, errors = [], []
    for threads in ("1", "3"):
        phase[0] = threads
        monkeypatch.setenv("VMC_THREADS", threads)
        learner = Learner(Config(arm=arm, seeds=tuple(range(K)), lattice_shape=SMALL))
        learner.step(150)
        learner.A[1] *= 1e12  # network 1 diverges: its part, and only it, stops learning
        learner.step(50)
        learners.append(learner)
        errors.append(positioning_error(learner, 1000, corrections=2))
    a, b = learners
    parts = [1, 2, 2] if K == 5 else [1, 1, 1]  # 5 networks in 3 parts: 2, 1 and 2; 3 in 1, 1 and 1
    assert calls["1"] and set(calls["1"]) == {K}  # one thread: every network in one call
    assert sorted(calls["3"]) == sorted(parts * len(calls["1"]))  # three: each call's networks in 3 parts
    for name in ("w", "theta", "A", "guard_count", "unseen_count", "diverged_at"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)
    assert a.diverged_at[1] == 150 and (a.diverged_at < 0).sum() == K - 1
    for name in ("target", "u", "winner", "theta_gross", "v_gross", "theta_final", "v_final"):
        np.testing.assert_array_equal(getattr(b.last, name), getattr(a.last, name), err_msg=name)
    np.testing.assert_array_equal(errors[1][np.isfinite(errors[1])], errors[0][np.isfinite(errors[0])])


def test_vmc_threads_must_be_a_number(monkeypatch):
    from vmc.core.threads import threads

    monkeypatch.setenv("VMC_THREADS", "two")
    with pytest.raises(ValueError, match="VMC_THREADS must be a whole number of threads, got 'two'"):
        threads()
    monkeypatch.setenv("VMC_THREADS", "0")
    assert threads() == 1


def test_evaluation_agrees_with_the_numpy_positioning(monkeypatch):
    learner = Learner(Config(seeds=(0, 1)))
    learner.step(500)
    targets = learner.config.workspace.sample(np.random.default_rng(5), (2, 300))
    compiled = positioning_error(learner, targets=targets)
    monkeypatch.setenv("VMC_KERNEL", "0")
    assert learner._world_kernel_reason() == "VMC_KERNEL=0 is set"
    plain = positioning_error(learner, targets=targets)
    np.testing.assert_allclose(compiled, plain, rtol=1e-12)
    monkeypatch.delenv("VMC_KERNEL")
    u = learner.world.look(targets)
    p, q = learner.position(u, corrections=2), learner.position(u[:, :100], corrections=2)
    assert p.winner.shape == (2, 300) and p.thetas.shape == (3, 2, 300, 3)
    np.testing.assert_array_equal(p.winner[:, :100], q.winner)


def test_compiled_positioning_agrees_in_blocks_and_with_unseen_targets():
    """Targets are positioned _BLOCK at a time (a short last block, a block with an unseen target)."""
    from vmc.model.learner import position

    learner = Learner(Config(seeds=(0, 1)))
    learner.step(300)
    u = learner.world.look(learner.config.workspace.sample(np.random.default_rng(6), (2, 333)))
    u[1, 40] = np.nan  # not seen by a camera: no winner to speak of, nothing to correct by
    u[0, 70, 2] = np.nan
    compiled = learner.position(u, corrections=2)
    plain = position(learner.w, learner.theta, learner.A, u, learner.world.move, 2, learner.metric)
    np.testing.assert_array_equal(compiled.winner, plain.winner)
    np.testing.assert_allclose(compiled.thetas, plain.thetas, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled.seen, plain.seen, rtol=0, atol=1e-12)
    assert np.isnan(compiled.seen[:, 1, 40]).all() and np.isfinite(compiled.seen[:, 1, 41]).all()
    # The compiled sine and cosine (fdlibm's polynomials) against libm's, beyond the reduction's range too.
    from vmc.model import kernel

    x = np.concatenate([np.linspace(-40, 40, 20001), [1e6, -3e7, np.pi / 4, -np.pi / 2]])
    sin, cos = np.array([kernel._sincos(v) for v in x]).T
    np.testing.assert_allclose(sin, np.sin(x), rtol=0, atol=4e-16)
    np.testing.assert_allclose(cos, np.cos(x), rtol=0, atol=4e-16)


def test_what_the_kernel_does_not_cover_runs_the_numpy_rule():
    gas = Learner(Config(input_map="gas", gas=GasConfig(), lattice_shape=SMALL))
    assert "neural-gas" in gas.kernel_reason
    gas.step(3)  # the NumPy rule, silently
    assert gas.t == 3
    with pytest.raises(RuntimeError, match="does not cover this learner: the neural-gas"):
        gas.step(1, kernel=True)
    assert Learner(Config(lattice_shape=SMALL)).kernel_reason is None


def test_a_short_run_converges_alike():
    """Rounding differences grow chaotically over a run, so per seed the curves differ; over
    seeds the kernel's and the NumPy rule's errors are alike (medians within a few per cent)."""
    config = Config(seeds=(0, 1, 2, 3))
    numpy_curve = run_curve(config, steps=1000, extend_at=None, eval_every=1000, eval_targets=300,
                            learner=_NumpyLearner(config))
    kernel_curve = run_curve(config, steps=1000, extend_at=None, eval_every=1000, eval_targets=300)
    a, b = np.median(numpy_curve.errors[-1], axis=0), np.median(kernel_curve.errors[-1], axis=0)
    assert np.all(np.abs(b / a - 1) < 0.15), (a, b)
    assert np.all(kernel_curve.errors[-1] < 0.5 * kernel_curve.errors[0])  # and it did learn


@pytest.mark.slow
@pytest.mark.parametrize("arm, seeds, steps", [("arm3", 8, 10_000), ("arm5", 8, 10_000)])
def test_a_full_run_converges_alike(arm, seeds, steps):
    config = Config(arm=arm, seeds=tuple(range(seeds)))
    numpy_curve = run_curve(config, steps=steps, extend_at=None, eval_every=steps // 5, eval_targets=1000,
                            learner=_NumpyLearner(config))
    kernel_curve = run_curve(config, steps=steps, extend_at=None, eval_every=steps // 5, eval_targets=1000)
    assert np.all(np.isfinite(kernel_curve.errors)) and not any(d >= 0 for d in kernel_curve.diverged_at)
    for e in (-2, -1):  # the last two evaluations
        a, b = np.median(numpy_curve.errors[e], axis=0), np.median(kernel_curve.errors[e], axis=0)
        assert np.all(np.abs(b / a - 1) < 0.1), (e, a, b)


class _NumpyLearner(Learner):
    """A learner that always takes the NumPy rule (the reference)."""

    def step(self, n: int = 1, kernel: bool | None = None) -> None:
        super().step(n, kernel=False)


# --- start-up: a saved map is read without yourdfpy ---------------------------------------------------


def test_a_saved_arm_reads_without_yourdfpy_and_moves_as_the_loaded_one(tmp_path):
    from vmc.io.maps import load_learner, save_learner
    from vmc.world.robot import RobotModelError
    from vmc.world.saved_arm import LazyURDF, chain_names

    learner = Learner(Config(arm="arm5", lattice_shape=SMALL))
    learner.step(5)
    learner.extend_last_segment(0.03)
    path = save_learner(learner, tmp_path / "m.npz")
    full, lazy = load_learner(path), load_learner(path, lazy_urdf=True)
    assert isinstance(lazy.world.base_arm.urdf, LazyURDF)
    assert lazy.world.arm.joint_names == full.world.arm.joint_names == learner.world.arm.joint_names
    assert lazy.world.arm.root_link == full.world.arm.root_link and lazy.world.arm.name == full.world.arm.name
    theta = np.random.default_rng(0).uniform(-1, 1, (20, 5))
    np.testing.assert_array_equal(lazy.world.arm.forward(theta), full.world.arm.forward(theta))  # extended too
    assert lazy.world.arm.extension == pytest.approx(0.03)
    np.testing.assert_array_equal(lazy.A, full.A)
    assert lazy.world.arm.urdf_string() == full.world.arm.urdf_string()  # the URDF model, loaded when asked
    text = full.world.base_arm.urdf_string()
    with pytest.raises(RobotModelError, match="malformed"):
        chain_names(text[: len(text) // 2], "end_effector")
    with pytest.raises(RobotModelError, match="'nowhere' not in the saved URDF"):
        chain_names(text, "nowhere")


def test_vmc_reach_imports_neither_yourdfpy_nor_numba(tmp_path):
    import subprocess
    import sys

    from vmc.io.maps import save_learner

    learner = Learner(Config(lattice_shape=SMALL))
    learner.step(5)
    path = save_learner(learner, tmp_path / "m.npz")
    code = ("import sys; from vmc.cli import main; main(['reach', '--map', sys.argv[1], '0.3', '0', '0.1']); "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'yourdfpy', 'trimesh', 'scipy', 'numba', 'lxml'}))")
    out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, check=True).stdout
    assert "correction 2" in out and out.strip().endswith("[]"), out
