"""Errors that become NaN or infinite are divergence, said in one line (vmc curve, vmc compare, the
app), never NaN figures. The positioning error is made non-finite from step 100 on for seed 1 (as
a learner whose state overflowed would measure it), by replacing the measurement the runs use."""

from __future__ import annotations

import numpy as np
import pytest

from vmc.cli import main
from helpers import wait_until

SMALL = ["--seeds", "2", "--steps", "200", "--lattice", "3x4x2", "--eval-every", "100", "--eval-targets", "10",
         "--no-plot", "--quiet"]


def _poisoned(real):
    def positioning_error(learner, n_targets=1000, corrections=2, targets=None):
        errors = real(learner, n_targets, corrections, targets)
        if learner.t >= 100:
            errors[1] = [np.nan, np.inf, np.nan][:errors.shape[1]]
        return errors
    return positioning_error


@pytest.fixture
def non_finite_errors(monkeypatch):
    import vmc.experiments.curves
    import vmc.experiments.variants

    for module in (vmc.experiments.curves, vmc.experiments.variants):
        monkeypatch.setattr(module, "positioning_error", _poisoned(module.positioning_error))


def test_vmc_curve_says_divergence_in_one_line_not_nan_figures(non_finite_errors, tmp_path, capsys):
    saved = tmp_path / "m.npz"
    code = main(["curve", "--out", str(tmp_path / "o"), *SMALL, "--save-final", str(saved)])
    out, err = capsys.readouterr()
    assert code == 1
    assert err == f"vmc: error: learning diverged (seed 1 at step 100); not saving {saved}\n"
    assert "nan" not in out.lower() and "inf " not in out
    assert "diverged (error not finite): seed 1 from step 100; the table leaves those values out" in out
    assert not saved.exists() and (tmp_path / "o" / "curve.csv").exists()  # the evidence is kept


def test_vmc_compare_and_curve_with_a_change_say_it_too(non_finite_errors, tmp_path, capsys):
    code = main(["compare", "default", "--out", str(tmp_path / "c"), "--change", "none", *SMALL])
    out, err = capsys.readouterr()
    assert code == 1 and err == "vmc: error: default: learning diverged (seed 1 at step 100)\n"
    assert "nan" not in out.lower() and "| default | learning diverged (seed 1 at step 100) |" in out
    code = main(["curve", "--out", str(tmp_path / "s"), *SMALL, "--shift-at", "150"])
    out, err = capsys.readouterr()
    assert code == 1 and err == "vmc: error: learning diverged (seed 1 at step 100)\n"
    assert "nan" not in out.lower()


def test_the_app_stops_on_an_error_that_is_not_finite():
    from app.tabs.top import progress_line
    from app.session import Session

    session = Session("arm3", 0, eval_targets=20, process=False)
    try:
        session.step(10)
        with session._lock:
            session.learner.theta[0, :] = np.nan  # not yet seen by a learning step: the measurement finds it
        session.extend()  # measures right after the change
        snap = session.snapshot()
        assert snap.message == ("learning stopped: learning diverged (seed 0 at step 10): the positioning error is "
                                "not finite (nan after the gross move, nan after 1 correction)")
        assert np.all(np.isfinite(snap.history[1])) and not snap.running  # no NaN point on the plot
        session.run()  # stops again at once, saying why
        assert wait_until(lambda: "learning diverged (seed 0 at step 10)" in session.snapshot().message)
        assert not session.running
        assert "nan" not in "".join(progress_line(snap))
    finally:
        session.close()
