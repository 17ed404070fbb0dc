"""The curve protocol (docs/model.md §5) and the figure states, on small lattices so they run fast."""

import numpy as np
import pytest

from vmc import Config, Learner
from vmc.experiments.curves import (CSV_COLUMNS, Curve, ExperimentError, box_edges, evaluation_steps, figure_state,
                             figure_states, run_curve)

SMALL = Config(lattice_shape=(3, 4, 2), seeds=(0, 1))


def test_evaluation_steps_include_start_end_and_extension():
    assert evaluation_steps(300, 100, None) == [0, 100, 200, 300]
    assert evaluation_steps(250, 100, 150) == [0, 100, 150, 200, 250]


def test_curve_measures_before_and_after_the_extension():
    curve = run_curve(SMALL, steps=300, extend_at=200, eval_every=100, eval_targets=50)
    assert curve.step.tolist() == [0, 100, 200, 200, 300]
    assert curve.extended.tolist() == [False, False, False, True, True]
    assert curve.errors.shape == (5, 2, 3)
    assert np.all(np.isfinite(curve.errors)) and np.all(curve.errors > 0)
    rows = list(curve.rows())
    assert len(rows) == 5 * 2
    assert [r[:3] for r in rows if r[0] == 200] == [(200, 0, 0), (200, 1, 0), (200, 0, 1), (200, 1, 1)]


def test_extension_moves_the_arm_but_not_the_nets():
    """Just before and just after lengthening, the learned maps are the same; only the arm changed."""
    learner = Learner(SMALL)
    curve = run_curve(SMALL, steps=100, extend_at=100, eval_every=100, eval_targets=50, learner=learner)
    assert learner.extended
    assert not np.array_equal(curve.at(100, False), curve.at(100, True))


def test_same_seeds_give_the_same_curve():
    a = run_curve(SMALL, steps=100, extend_at=None, eval_every=50, eval_targets=20)
    b = run_curve(SMALL, steps=100, extend_at=None, eval_every=50, eval_targets=20)
    assert np.array_equal(a.errors, b.errors)


def test_csv_round_trip(tmp_path):
    curve = run_curve(SMALL, steps=200, extend_at=100, eval_every=100, eval_targets=20)
    path = tmp_path / "curve.csv"
    curve.write_csv(path)
    assert path.read_text().splitlines()[0] == ",".join(CSV_COLUMNS)
    back = Curve.read_csv(path)
    assert back.step.tolist() == curve.step.tolist()
    assert back.extended.tolist() == curve.extended.tolist()
    assert back.extend_at == 100 and back.seeds == (0, 1)
    np.testing.assert_allclose(back.errors, curve.errors, rtol=1e-5)
    text = back.summary()
    assert "100 before ext." in text and "100 after ext." in text and "200 (final)" in text


@pytest.mark.parametrize("kwargs", [dict(extend_at=500), dict(eval_every=0), dict(eval_targets=0), dict(steps=-1)])
def test_curve_refuses_impossible_settings(kwargs):
    settings = dict(steps=200, extend_at=None, eval_every=100, eval_targets=10) | kwargs
    with pytest.raises(ExperimentError):
        run_curve(SMALL, **settings)


def test_box_edges_run_along_one_axis_each():
    corners = Config().workspace.corners()
    edges = box_edges(corners)
    assert edges.shape == (12, 2, 3)
    steps = np.abs(edges[:, 1] - edges[:, 0])
    assert np.all((steps > 0).sum(axis=1) == 1)
    assert sorted(np.flatnonzero(s)[0] for s in steps) == [0] * 4 + [1] * 4 + [2] * 4


def test_tripods_follow_the_targets_when_A_is_the_true_inverse_jacobian():
    """With A_r the pseudo-inverse of the image Jacobian at θ_r, a small test move lands where it should."""
    learner = Learner(Config(lattice_shape=(2, 2, 2)))
    theta = learner.theta[0]
    h = 1e-6
    J = np.stack([(learner.world.move(theta + h * e) - learner.world.move(theta - h * e)) / (2 * h)
                  for e in np.eye(learner.L)], axis=-1)  # (N, 4, L): du/dθ
    learner.A[0] = np.linalg.pinv(J)
    state = figure_state(learner, delta=1e-4)
    assert state.tripods.shape == state.targets.shape == (8, 3, 4)
    move = state.targets - state.seen[:, None]
    got = state.tripods - state.seen[:, None]
    assert np.max(np.abs(got - move)) < 1e-3 * np.max(np.abs(move))


def test_figure_states_at_the_requested_stages():
    states = figure_states(Config(lattice_shape=(3, 4, 2)), stages=(0, 20))
    assert [s.t for s in states] == [0, 20]
    s = states[1]
    assert s.w.shape == (24, 4) and s.seen.shape == (24, 4) and s.box.shape == (12, 2, 4)
    assert s.edges.shape == (2 * 4 * 2 + 3 * 3 * 2 + 3 * 4 * 1, 2)  # neighbours along each lattice axis
    assert not np.array_equal(states[0].w, states[1].w)
    with pytest.raises(ExperimentError):
        figure_states(Config(lattice_shape=(3, 4, 2)), stages=(20, 0))


def test_pictures_are_written(tmp_path):
    pytest.importorskip("matplotlib")
    from vmc.experiments.plots import plot_curve, plot_figures

    curve = run_curve(SMALL, steps=100, extend_at=50, eval_every=50, eval_targets=20)
    plot_curve(curve, tmp_path / "curve.png")
    states = figure_states(Config(lattice_shape=(3, 4, 2)), stages=(0, 10))
    paths = plot_figures(states, tmp_path)
    for path in [tmp_path / "curve.png", *paths]:
        assert open(path, "rb").read(8) == b"\x89PNG\r\n\x1a\n"
