"""Issue 21 without a browser: the words and numbers the page shows, the plot's axes and series, the
robots' names in the list, why a first run waits, the command line of a show, the curve's files.
(tests/test_browser_show.py, test_browser_audience.py and test_browser_recording.py drive a page.)"""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from app.__main__ import parse_args, robot_label
from app.commands.run import DEMO_SPEED
from app.error_plot import log_ticks, plot_spec, x_right, y_range
from app.pages import panel_width
from app.session import Session, book_figure
from app.tabs.top import progress_line
from app.words import error_text
from vmc import Config

ROBOT = """<?xml version="1.0"?>
<robot name="{name}">
  <link name="base"/><link name="upper"/><link name="tip"/>
  <joint name="turn" type="revolute"><parent link="base"/><child link="upper"/><axis xyz="0 0 1"/>
    <origin xyz="0 0 0.1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="end" type="fixed"><parent link="upper"/><child link="tip"/><origin xyz="0.3 0 0"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def session():
    s = Session(eval_targets=50)
    s.step(300)
    yield s
    s.close()


def test_errors_read_to_three_significant_figures():
    assert [error_text(x) for x in (0.0181, 0.004249, 0.000271, 0.00001234, 1.5)] == \
        ["0.0181", "0.00425", "0.000271", "0.0000123", "1.50"]
    assert error_text(float("nan")) == "not finite (diverged)"


def test_the_log_axis_is_labelled_by_decade_and_never_zero():
    lo, hi = y_range([0.31, 0.00027])
    assert (lo, hi) == (0.0002, 1.0)
    splits, labels = log_ticks(1e-4, 1.0)
    named = [label for label in labels if label]
    assert named == ["10⁻⁴", "10⁻³", "0.01", "0.1", "1"] and "0" not in labels
    assert len(splits) == len(labels) and splits == sorted(splits)


def test_past_t_max_the_x_axis_grows_in_half_t_max_steps():
    assert x_right(10_000, 3_000) == 10_000
    assert x_right(10_000, 10_000) == 10_000  # the run's end on the edge
    assert x_right(10_000, 10_000, mark_at_end=True) == 15_000  # a mark there gets room
    assert [x_right(10_000, t) for t in (10_001, 14_999, 15_000, 80_000)] == [15_000, 15_000, 20_000, 85_000]


def test_the_plot_has_three_curves_the_book_line_only_in_the_book_scene_and_the_previous_run(session):
    snap = session.snapshot()
    spec = plot_spec(snap)
    labels = [s["label"] for s in spec["series"]]
    assert labels[1:4] == ["after the gross move", "after 1 correction", "after 2 corrections"]
    assert "book (Fig. 11.7), 2 corrections" in labels and snap.book_scene == "11.7"
    for column in spec["data"][1:4]:  # lines have points or +inf (a gap uPlot leaves out), never NaN
        assert not np.isnan(column).any() and np.isfinite(column).sum() >= 3
    assert spec["axes"][1]["values"].count("") < len(spec["axes"][1]["values"])
    other = dataclasses.replace(snap, book_scene=None,
                                previous=("before: arm5, seed 1", tuple(np.asarray(a) for a in snap.history)))
    labels = [s["label"] for s in plot_spec(other)["series"]]
    assert not any("book" in label for label in labels)
    assert "before: arm5, seed 1 (1 correction)" in labels
    assert book_figure("arm5", Config(arm="arm5")) == "11.9" and book_figure("arm3", Config(
        arm="arm3", lattice_shape=(5, 5, 5))) is None


def test_a_new_network_keeps_the_last_curve_for_comparison(session):
    session.reset(seed=4)
    snap = session.snapshot()
    label, history = snap.previous
    assert label == "before: arm3, seed 0" and len(history[0]) >= 3
    session.set_options(relearn=True)
    session.reset(seed=0)
    session.step(200)  # a curve of some points: a network at step 0 leaves none to compare with
    session.set_options(relearn=False)
    session.reset(seed=0)
    assert session.snapshot().previous[0] == "before: arm3, seed 0, fast re-learning"


def test_the_progress_line_says_why_a_run_has_not_started(session):
    snap = dataclasses.replace(session.snapshot(), running=True, rate=0.0,
                               note="numba compiles the 5-joint rule: once per machine, up to half a minute")
    head, rest = progress_line(snap)
    assert head.startswith("step ") and "starting… (numba compiles the 5-joint rule" in rest


def test_a_fresh_learner_process_says_it_prepares_the_5_joint_rule():
    """numba compiles the 5-joint rule (a function of its own) at its first use in a process: the
    learner process says so before its first batch, and the page shows it beside "starting…"."""
    code = ("from vmc import Config, Learner; from app.trainer import preparing; "
            "print(preparing(Learner(Config(arm='arm5', seeds=(0,)))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    line = out.stdout.strip()
    if line == "None":
        pytest.skip("numba is not installed: the NumPy rule needs no compiling")
    assert "5-joint rule" in line and "once per machine" in line


def test_a_robot_from_the_command_line_is_named_for_itself_and_never_replaces_another(tmp_path):
    kuka = tmp_path / "kuka_description" / "urdf"
    kuka.mkdir(parents=True)
    (kuka / "model.urdf").write_text(ROBOT.format(name="model"))
    assert robot_label(Config(arm=str(kuka / "model.urdf"), ee_link="tip"), "--urdf") == "kuka_description (--urdf)"
    (tmp_path / "panda.urdf").write_text(ROBOT.format(name="panda"))
    name = robot_label(Config(arm=str(tmp_path / "panda.urdf"), ee_link="tip"), "--urdf")
    assert name == "panda (--urdf)"
    s = Session(robots={name: Config(arm=str(tmp_path / "panda.urdf"), ee_link="tip")}, eval_targets=10)
    try:
        assert name in s.robots
        if "panda" in s._gallery or any(r == "panda" for r in s.robots):
            assert "panda" in s.robots  # the gallery's Panda stays in the list
    finally:
        s.close()


def test_the_command_line_of_a_show():
    args = parse_args([])
    assert args.speed == pytest.approx(DEMO_SPEED) and args.token is None and args.record is None
    assert parse_args(["--speed", "max"]).speed is None and parse_args(["--speed", "50"]).speed == 50.0
    opened = parse_args(["--host", "0.0.0.0"])
    assert opened.token and len(opened.token) >= 12  # open to the network: a control token, printed at start
    assert parse_args(["--host", "0.0.0.0", "--no-token"]).token is None
    assert parse_args(["--host", "0.0.0.0", "--view-only"]).token is None
    assert parse_args(["--token", "my-show-token"]).token == "my-show-token"
    for argv in (["--speed", "0"], ["--speed", "fast"], ["--token", "a b"], ["--token", "x", "--view-only"],
                 ["--no-token", "--view-only"], ["--record", "/no/such/folder/run.viser"]):
        with pytest.raises(SystemExit):
            parse_args(argv)


def test_the_panel_is_as_wide_as_the_window_wants():
    assert panel_width(850, 1400) == 430 and panel_width(850, 966) == 430
    assert 520 <= panel_width(1080, 1920) <= 560 and panel_width(1080, 1490) == panel_width(1080, 1920)
    assert panel_width(700, 900) == 400  # the six tabs' names need 400 px


def test_the_curve_files(session):
    from app.curve_files import curve_csv, curve_png, file_stem

    session.extend()
    snap = session.snapshot()
    text = curve_csv(snap).decode()
    lines = [line for line in text.splitlines() if not line.startswith("#")]
    assert lines[0] == "step,after_gross_move,after_1_correction,after_2_corrections,event"
    assert any(line.endswith(",extend") for line in lines[1:])
    assert len(lines) - 1 == len(snap.history[0])
    png = curve_png(snap)
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    assert file_stem(snap) == f"vmc-arm3-seed{snap.seed}-step{snap.t}"
    session.restore()


def test_the_camera_pictures_are_large_enough_to_enlarge():
    """960 px wide: the panel shows them at its own width (540 px at 1920 × 1080), viser's ⤢ at up to
    960; their source is one function (app.picture.camera_picture), for another picture to take."""
    from app import App

    app = App(port=0, environment_map=False)
    try:
        app.session.step(20)
        app.panel.cameras._picture_time = 0.0
        app.push()
        for i, handle in enumerate(app.panel.cameras.pictures):
            assert handle.image.shape[1] == 960 and handle.image.shape[0] >= 320
            assert handle.label == f"camera {i + 1}: the lattice at t = 20"
    finally:
        app.close()
