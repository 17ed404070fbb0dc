"""The app's learner process: training happens there, bit for bit as in one process.

Each test compares what the session trained, with commands given while the learner process was
running, against a plain `vmc.Learner` given the same steps and commands at the same step counts.
"""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from app.error_plot import MARKS, plot_spec
from app.session import Session
from app.trainer import cpu_seconds
from vmc import Config, Learner, Schedules
from helpers import wait_until


def same_state(a: Learner, b: Learner) -> bool:
    return a.t == b.t and all(np.array_equal(getattr(a, n), getattr(b, n)) for n in ("w", "theta", "A"))


@pytest.fixture
def session():
    s = Session("arm3", 0, eval_targets=50, speed=None)
    yield s
    s.close()


def test_training_runs_in_another_process_bit_for_bit(session, monkeypatch):
    steps_here = []  # learning steps taken in this (the app's) process
    original = Learner._step
    monkeypatch.setattr(Learner, "_step", lambda self, *a: (steps_here.append(1), original(self, *a))[1])
    session.run()
    assert wait_until(lambda: session.learner.t > 1500, 60)
    pid = session.trainer_pid
    assert pid is not None and pid != os.getpid() and cpu_seconds(pid) > 0
    assert not steps_here  # every step so far was taken there, not here
    session.pause()
    t = session.learner.t
    time.sleep(0.2)
    assert session.learner.t == t and not session.running
    reference = Learner(Config(arm="arm3", seeds=(0,)))
    reference.step(t)
    assert same_state(session.learner, reference)
    assert len(session.history.arrays()[0]) >= 3  # the plot was fed while it ran


def test_commands_while_running_land_at_one_step_exactly(session):
    """Extend, new schedules, a Step and a camera nudge given while the process trains: each lands
    between two steps, and the result is what a plain learner given them there computes."""
    session.set_speed(2000)  # still running, far from the pause at t_max, when each command comes
    session.run()
    events = []
    for command in ("extend", "schedules", "step", "nudge", "restore"):
        t = session.learner.t
        assert wait_until(lambda: session.learner.t > t + 300, 30)
        if command == "extend":
            session.extend()
        elif command == "schedules":
            schedules = session.set_schedules(sigma_out_final=0.3, eps_out_initial=0.8)
        elif command == "step":
            session.step(7)
        elif command == "nudge":
            session.shift_camera(1, 0.01, 0.0, 0.0, 1.0, 0.0)
        else:
            session.restore()
        events.append((command, session.learner.t))
        assert session.running
    session.pause()
    session.set_speed(None)
    end = session.learner.t

    reference = Learner(Config(arm="arm3", seeds=(0,)))
    for command, t in events:
        if command == "step":
            reference.step(t - 7 - reference.t)  # the Step button's 7 steps are steps like the others
        reference.step(t - reference.t)
        if command == "extend":
            reference.extend_last_segment()
        elif command == "schedules":
            reference.set_schedules(schedules)
        elif command == "nudge":
            reference.world.shift_camera(1, 0.01, 0.0, 0.0, 1.0, 0.0)
        elif command == "restore":
            reference.restore_segment()
    reference.step(end - reference.t)
    assert same_state(session.learner, reference)
    assert session.learner.world.cameras == reference.world.cameras and session.learner.world.cameras_moved
    assert not session.learner.extended


def test_the_book_run_in_the_process_equals_the_one_in_this_process():
    results = []
    for process in (True, False):
        s = Session("arm3", 0, eval_targets=50, process=process, speed=None)
        try:
            s.reproduce_book()
            assert wait_until(lambda: not s.running, 120)
            snap = s.snapshot()
            results.append((snap, s.learner.w.copy(), s.learner.A.copy()))
        finally:
            s.close()
    (a, wa, Aa), (b, wb, Ab) = results
    assert a.t == b.t == 10_000 and a.extended and b.extended
    assert a.marks == b.marks == ((7000, "extend"),)
    np.testing.assert_array_equal(wa, wb)
    np.testing.assert_array_equal(Aa, Ab)
    for steps in (a.history[0], b.history[0]):
        assert {6000, 7000, 10_000} <= set(steps.tolist())
    assert a.message == b.message and "book run done" in a.message


def test_a_learner_process_that_dies_is_replaced_by_training_here(session):
    # At a limited speed, so that the run is still under way after the takeover: unlimited, the
    # compiled rule can reach its pause at t_max = 10 000 before the last checks.
    session.set_speed(2000)
    session.run()
    assert wait_until(lambda: session.learner.t > 500, 30)
    os.kill(session.trainer_pid, 9)
    assert wait_until(lambda: "training in the app's own process" in session.snapshot().message, 10)
    t = session.learner.t
    assert wait_until(lambda: session.learner.t > t + 500, 30)  # it goes on learning, from where it was
    assert session.running and session.trainer_pid is None
    assert session.learner.t < 10_000
    session.pause()
    assert np.all(np.isfinite(session.learner.w))


def test_closing_the_session_ends_the_learner_process():
    s = Session("arm3", 0, eval_targets=50, speed=None)
    s.run()
    assert wait_until(lambda: s.trainer_pid is not None and s.learner.t > 100, 30)
    process = s._link.process
    s.close()
    assert process.poll() is not None


def test_a_new_network_while_running_is_trained_from_its_start(session):
    # At a limited speed, so that the run is still under way (far from its pause at t_max) when
    # the new network comes: the compiled rule reaches t_max = 10 000 in well under a second.
    session.set_speed(2000)
    session.run()
    assert wait_until(lambda: session.learner.t > 500, 30)
    session.reset(seed=5)
    assert session.running
    assert wait_until(lambda: session.learner.t > 300, 30)
    session.pause()
    session.set_speed(None)
    reference = Learner(Config(arm="arm3", seeds=(5,), schedules=Schedules()))
    reference.step(session.learner.t)
    assert same_state(session.learner, reference)


def test_fast_relearning_says_what_it_noticed_and_marks_it():
    """With "Fast re-learning" on, the alarm (raised in the learner process, read from the mirror)
    becomes a mark on the error plot and a sentence naming the kind of change."""
    for change, expected in (("extend", "the arm changed"), ("camera", "a camera moved")):
        s = Session("arm3", 0, eval_targets=20, process=change == "extend", speed=None)
        try:
            s.set_options(relearn=True)
            s.reset()
            if change == "extend":
                s.run()
                assert wait_until(lambda: s.learner.t >= 7000, 60)
                s.extend()
            else:
                s.step(7000)
                s.shift_camera(1, 0.02, 0.0, 0.01, 1.0, 0.5)
            changed_at = s.learner.t
            if change == "extend":
                # ... until the live plot has a point after the alarm (it evaluates ~5 times a second)
                assert wait_until(lambda: s.snapshot().history[0].max() > changed_at + 40, 30)
                said = s.snapshot().message  # (Pause then says so in its turn)
                s.pause()
            else:
                s.step(100)
                said = s.snapshot().message
            snap = s.snapshot()
            noticed = [t for t, kind in snap.marks if kind == "noticed"]
            assert len(noticed) == 1 and changed_at < noticed[0] <= changed_at + 40, (noticed, changed_at)
            assert f"noticed a change at step {noticed[0]}: {expected} (epipolar test)" in said
            # On the plot it sits on the first evaluation after the alarm (alarms fall between them).
            spec = plot_spec(snap)
            column = next(i for i, series in enumerate(spec["series"]) if series is MARKS["noticed"][0])
            x, noticed_series = spec["data"][0], spec["data"][column]
            shown = np.flatnonzero(np.isfinite(noticed_series))  # +inf: no point (app/error_plot.py)
            steps = snap.history[0]
            assert len(shown) == 1 and x[shown[0]] == steps[steps > noticed[0]][0]
        finally:
            s.close()
