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


def test_a_learner_diverged_past_the_guard_is_never_saved(tmp_path):
    """A state no learner has (NaN, or 1e200 as a hostile map held), not yet marked diverged by a
    learning step: save_learner refuses it as it refuses a diverged learner, and writes nothing
    (the app once saved it: "saved map UPPER.npz (step 500)", with diverged_at = -1 in the file)."""
    from vmc import Config, Learner
    from vmc.io.maps import MapFileError, save_learner

    learner = Learner(Config(lattice_shape=(3, 4, 2), seeds=(4, 5)))
    learner.step(5)
    good = save_learner(learner, tmp_path / "good")
    before = good.read_bytes()
    for name, value in (("theta", np.nan), ("A", 1e200), ("w", -np.inf)):
        broken = Learner(Config(lattice_shape=(3, 4, 2), seeds=(4, 5)))
        broken.step(5)
        getattr(broken, name)[1] = value
        with pytest.raises(MapFileError) as info:
            save_learner(broken, good)
        assert str(info.value).startswith(f"not saving: learning diverged (seed 5 at step 5: its {name} holds "), info.value
        assert good.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["good.npz"]


def test_the_app_does_not_save_a_network_whose_error_is_not_finite(tmp_path):
    from app.session import Session
    from vmc.io.maps import MapFileError

    session = Session("arm3", 0, eval_targets=20, process=False)
    try:
        session.step(10)
        with session._lock:
            session.learner.theta[0, :] = np.nan  # not yet seen by a learning step: the measurement finds it
        session.extend()
        assert session.snapshot().message.startswith("learning stopped: learning diverged (seed 0 at step 10)")
        assert session.learner.diverged_at[0] == -1  # the guard never saw it
        with pytest.raises(MapFileError, match=r"^not saving: learning diverged \(seed 0 at step 10: its theta "
                                               r"holds NaN or inf\); Reset, or save with allow_diverged$"):
            session.save_map(tmp_path / "UPPER.npz")
        assert not (tmp_path / "UPPER.npz").exists()
    finally:
        session.close()
