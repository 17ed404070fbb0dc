"""vmc.experiments.protocol: the one training driver (plans of steps, evaluations and changes of the world)."""

from __future__ import annotations

import numpy as np
import pytest

from vmc import Config, DivergenceError, InitConfig, Learner
from vmc.core.checks import ExperimentError
from vmc.experiments.protocol import Driver, Event, Plan, Throttle

SMALL = Config(lattice_shape=(4, 5, 3), seeds=(0,))


def test_the_book_plan():
    plan = Plan.book()
    assert plan.steps == 10_000 and [(e.at, e.kind) for e in plan.events] == [(7000, "extend")]
    assert plan.evaluation_steps() == list(range(0, 10_001, 100))
    assert plan.quoted == (6000, 7000, 10_000) and plan.name == "book"
    assert plan.next_stop(6950) == 7000 and plan.next_stop(10_000) is None
    assert Plan.book(500, 250, 200).evaluation_steps() == [0, 200, 250, 400, 500]


def test_plans_refuse_impossible_steps_in_one_line():
    with pytest.raises(ExperimentError, match="outside the run"):
        Plan.book(steps=100, extend_at=200)
    with pytest.raises(ExperimentError, match="unknown change"):
        Event(10, "explode")
    with pytest.raises(ExperimentError, match=">= 1"):
        Event(0, "extend")
    with pytest.raises(ExperimentError, match="eval_every"):
        Plan(100, eval_every=0)


def test_run_measures_before_and_after_each_change_in_order():
    learner = Learner(SMALL)
    seen = []
    plan = Plan(300, eval_every=100, evaluations=(150,),
                events=(Event(150, "extend"), Event(200, "shift", camera=2, shift=(0.01, 0, 0, 1, 0)),
                        Event(250, "restore")))
    Driver(learner, plan, evaluate=lambda lrn: seen.append((lrn.t, lrn.extended, lrn.world.cameras_moved)),
           on_event=lambda e: seen.append((e.kind, learner.t))).run()
    assert seen == [(0, False, False), (100, False, False),
                    (150, False, False), ("extend", 150), (150, True, False),
                    (200, True, False), ("shift", 200), (200, True, True),
                    (250, True, True), ("restore", 250), (250, False, True), (300, False, True)]


def test_training_in_chunks_is_bit_for_bit_one_run():
    """advance(n) stops at evaluation steps and changes; however the steps are cut, the result
    is that of a plain learner given the same change at the same step."""
    a = Learner(SMALL)
    driver = Driver(a, Plan(eval_every=40, events=(Event(130, "extend"),)))
    taken = [driver.advance(37) for _ in range(8)]
    assert taken == [37, 3, 37, 3, 37, 3, 10, 30]  # cut at 40, 80, 120, the extension at 130, 160
    b = Learner(SMALL)
    b.step(130)
    b.extend_last_segment()
    b.step(a.t - 130)
    assert a.t == 160 and all(np.array_equal(getattr(a, n), getattr(b, n)) for n in ("w", "theta", "A"))


def test_a_stop_pauses_the_run_and_resume_goes_on():
    learner = Learner(SMALL)
    driver = Driver(learner, Plan(eval_every=None).stopping_at(50))
    assert driver.train(80) == 50 and driver.stopped and learner.t == 50
    assert driver.train(10) == 0
    driver.resume()
    assert driver.train(10) == 10 and learner.t == 60


def test_throttled_evaluations_keep_the_round_thousands():
    throttle = Throttle(seconds=3600.0, always_every=1000)
    assert [throttle(t) for t in (100, 200, 1000, 1100, 2000)] == [True, False, True, False, True]


def test_divergence_is_one_line_and_stops_the_run():
    """The app's way: a diverged network stops the run with a one-line message, nothing raised."""
    config = Config.book(lattice_shape=(4, 5, 3), seeds=(0,), init=InitConfig(kind="book", a_range=1e7))
    driver = Driver(Learner(config), Plan(eval_every=None), stop_on_divergence=True)
    driver.train(500)
    assert driver.stopped and driver.error.startswith("learning diverged (seed 0 at step")
    assert "\n" not in driver.error
    with pytest.raises(DivergenceError):  # run() (the command line's way) raises it
        Driver(Learner(config), Plan(100, eval_every=None), stop_on_divergence=True).run()
