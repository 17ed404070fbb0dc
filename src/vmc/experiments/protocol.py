"""The one training driver: a learner trained through a plan of steps, evaluations and changes.

A `Plan` says how long a run lasts, at which steps the positioning error is measured, and at
which steps the world changes (the last segment lengthened or restored, a camera moved — the
learner is never told) or the run stops. `Driver` carries a plan out on a learner, calling hooks
at evaluations, changes and after each stretch of learning. Everything that trains goes through
it: `vmc curve` (experiments.run_curve), `vmc compare` (variants.run_variant), the figures, the
diagonal path, and the app, both in its learner process and in its own.

At a step that holds both an evaluation and a change, the driver measures just before and just
after the change (the book's Fig. 11.7 does so at the extension). Evaluations themselves learn
nothing; they draw their targets from the learner's own evaluation generators.

    plan = Plan.book()                       # 10 000 steps, extend after 7000, measure every 100
    driver = Driver(learner, plan, evaluate=lambda lrn: print(lrn.t, positioning_error(lrn)))
    driver.run()                             # or: driver.advance(n) in chunks, as the app does
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable

import numpy as np

from ..core.checks import ExperimentError, first_line

EVENT_KINDS = ("extend", "restore", "shift", "stop")
# The book's run (Fig. 11.7): 10 000 steps, the last segment lengthened after 7000, the error
# measured every 100 steps; its text quotes the error after 6000 steps.
BOOK_STEPS, BOOK_EXTEND_AT, BOOK_EVAL_EVERY, BOOK_QUOTED = 10_000, 7000, 100, 6000


@dataclasses.dataclass(frozen=True)
class Event:
    """A change at step `at` (after that many learning steps): "extend" the last segment by
    `extension` (None: the config's), "restore" it, "shift" camera `camera` (1 or 2) by `shift` =
    (dx, dy, dz, yaw_deg, pitch_deg) (World.shift_camera, which refuses too large a nudge), or
    "stop" the run there."""

    at: int
    kind: str = "extend"
    camera: int = 2
    shift: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    extension: float | None = None

    def __post_init__(self):
        if self.kind not in EVENT_KINDS:
            raise ExperimentError(f"unknown change {self.kind!r}; choose one of {list(EVENT_KINDS)}")
        if isinstance(self.at, bool) or not isinstance(self.at, (int, np.integer)) or self.at < 1:
            raise ExperimentError(f"a change's step must be a whole number >= 1, got {self.at!r}")
        object.__setattr__(self, "at", int(self.at))
        if self.camera not in (1, 2):
            raise ExperimentError(f"camera must be 1 or 2, got {self.camera}")
        shift = tuple(float(x) for x in self.shift)
        if len(shift) != 5 or not np.all(np.isfinite(shift)):
            raise ExperimentError(f"shift must be 5 finite numbers dx,dy,dz,yaw_deg,pitch_deg, got {self.shift!r}")
        object.__setattr__(self, "shift", shift)

    def apply(self, learner) -> None:
        """Change the learner's world (nothing for "stop")."""
        if self.kind == "extend":
            learner.extend_last_segment(self.extension)
        elif self.kind == "restore":
            learner.restore_segment()
        elif self.kind == "shift":
            learner.world.shift_camera(self.camera - 1, *self.shift)

    def describe(self) -> str:
        if self.kind == "extend":
            return f"last segment lengthened after {self.at} steps"
        if self.kind == "restore":
            return f"last segment restored after {self.at} steps"
        if self.kind == "shift":
            dx, dy, dz, yaw, pitch = self.shift
            return (f"camera {self.camera} moved by ({dx:g}, {dy:g}, {dz:g}), turned {yaw:g}° yaw, {pitch:g}° pitch "
                    f"after {self.at} steps")
        return f"stop after {self.at} steps"


@dataclasses.dataclass(frozen=True)
class Plan:
    """What a run does. steps: where it ends (None: it goes on until stopped, as the app's);
    eval_every: measure at every multiple of it (None: never), and at the start and the end;
    evaluations: further steps to measure at; events: the changes (Event), in any order;
    quoted: the steps a summary of the run quotes (the book's); name: what to call it."""

    steps: int | None = None
    eval_every: int | None = BOOK_EVAL_EVERY
    evaluations: tuple[int, ...] = ()
    events: tuple[Event, ...] = ()
    quoted: tuple[int, ...] = ()
    name: str = ""

    def __post_init__(self):
        if self.steps is not None and (isinstance(self.steps, bool) or int(self.steps) != self.steps or self.steps < 0):
            raise ExperimentError(f"steps must be a whole number >= 0, got {self.steps!r}")
        if self.eval_every is not None and (int(self.eval_every) != self.eval_every or self.eval_every < 1):
            raise ExperimentError(f"eval_every must be >= 1, got {self.eval_every}")
        for e in self.events:
            if not isinstance(e, Event):
                raise ExperimentError(f"a plan's events must be Event, got {e!r}")
            if self.steps is not None and e.at > self.steps:
                raise ExperimentError(f"{e.kind} at step {e.at} lies outside the run (1..{self.steps})")
        object.__setattr__(self, "evaluations", tuple(sorted({int(t) for t in self.evaluations})))
        object.__setattr__(self, "events", tuple(sorted(self.events, key=lambda e: e.at)))

    @classmethod
    def book(cls, steps: int = BOOK_STEPS, extend_at: int | None = BOOK_EXTEND_AT,
             eval_every: int = BOOK_EVAL_EVERY) -> "Plan":
        """The book's learning curve (Fig. 11.7): learn, measure every `eval_every` steps, lengthen
        the last segment after `extend_at` steps (None: never), stop after `steps`."""
        events = () if extend_at is None else (Event(extend_at, "extend"),)
        quoted = tuple(t for t in (BOOK_QUOTED,) if t < steps and t != extend_at)
        quoted += tuple(e.at for e in events) + (steps,)
        return cls(steps, eval_every, events=events, quoted=quoted, name="book")

    @classmethod
    def change(cls, steps: int, event: Event | None, eval_every: int = BOOK_EVAL_EVERY, dense_every: int = 25,
               dense_span: int = 500, evaluations: tuple[int, ...] = ()) -> "Plan":
        """A run with one change (or none): measured every `eval_every` steps, at `evaluations`, and
        every `dense_every` steps for `dense_span` steps after the change, so recovery is seen."""
        if event is None:
            return cls(steps, eval_every, evaluations=tuple(evaluations))
        dense = range(event.at, min(steps, event.at + dense_span) + 1, dense_every)
        return cls(steps, eval_every, evaluations=tuple(dense) + tuple(evaluations), events=(event,))

    def stopping_at(self, step: int | None) -> "Plan":
        """This plan with (only) a stop after `step` steps added; None removes the stops."""
        events = tuple(e for e in self.events if e.kind != "stop")
        return dataclasses.replace(self, events=events + (() if step is None else (Event(int(step), "stop"),)))

    @property
    def open_ended(self) -> bool:
        """No end and no events: the app's ordinary running."""
        return self.steps is None and not self.events

    def is_evaluation(self, t: int) -> bool:
        """Whether the error is measured after `t` steps (the start, multiples, extra steps, changes, the end)."""
        if self.eval_every is not None and t % self.eval_every == 0:
            return True
        return t == self.steps or t in self.evaluations or any(e.at == t for e in self.events)

    def events_at(self, t: int) -> list[Event]:
        return [e for e in self.events if e.at == t]

    def next_stop(self, t: int) -> int | None:
        """The first step after `t` where something happens: an evaluation, an event, the end."""
        candidates = [t2 for t2 in self.evaluations if t2 > t] + [e.at for e in self.events if e.at > t]
        if self.eval_every is not None:
            candidates.append((t // self.eval_every + 1) * self.eval_every)
        if self.steps is not None:
            candidates = [c for c in candidates if c < self.steps] + ([self.steps] if self.steps > t else [])
        return min(candidates, default=None)

    def evaluation_steps(self, start: int = 0) -> list[int]:
        """Every evaluation step from `start` to the end (a plan with an end)."""
        if self.steps is None:
            raise ExperimentError("an open-ended plan has no list of evaluation steps")
        every = [] if self.eval_every is None else range(start - start % self.eval_every, self.steps + 1, self.eval_every)
        steps = set(every) | set(self.evaluations) | {e.at for e in self.events} | {self.steps}
        return sorted(t for t in steps if t >= start)


class Throttle:
    """An evaluation policy for running at full speed: yes at most every `seconds` (wall clock),
    and always at multiples of `always_every` steps (so long runs keep a regular trace)."""

    def __init__(self, seconds: float = 0.2, always_every: int = 1000):
        self.seconds, self.always_every = seconds, always_every
        self.last = -math.inf

    def __call__(self, t: int) -> bool:
        now = time.perf_counter()
        if t % self.always_every == 0 or now - self.last >= self.seconds:
            self.last = now
            return True
        return False


class Driver:
    """Trains `learner` through `plan`, calling the hooks; the one training loop of vmc.

    evaluate(learner): at each evaluation step (where `wants_evaluation(t)` agrees; by default
        always), and just before and after each change at an evaluation step.
    on_event(event): after a change has been made (and when the run reaches a "stop").
    progress(t, steps): after each stretch of learning.
    State: step_seconds, the measured cost of one learning step (an exponential average, weight
    0.2 for the newest stretch); stopped, True once the run has ended (its end, a "stop", an
    error); error, the one-line message of an ArithmeticError or RuntimeError (a diverged
    network is a vmc.DivergenceError) that stopped learning, else None.
    """

    def __init__(self, learner, plan: Plan = Plan(), *, evaluate: Callable | None = None,
                 on_event: Callable | None = None, progress: Callable[[int, int | None], None] | None = None,
                 wants_evaluation: Callable[[int], bool] | None = None, stop_on_divergence: bool = False):
        self.learner, self.plan = learner, plan
        self.stop_on_divergence = stop_on_divergence
        self.evaluate_hook, self.on_event, self.progress = evaluate, on_event, progress
        self.wants_evaluation = wants_evaluation
        self.step_seconds = 1e-3
        self.error: str | None = None
        self._exception: BaseException | None = None
        self.stopped = plan.steps is not None and learner.t >= plan.steps

    def evaluate(self) -> None:
        """Measure now (the hook), whatever the plan says: for a caller's own occasions."""
        if self.evaluate_hook is not None:
            self.evaluate_hook(self.learner)

    def run(self) -> "Driver":
        """Carry the plan out to its end (a plan with an end, or one that stops): measure at the
        start if it is an evaluation step, then learn. An error that stopped it is raised here."""
        if self.plan.steps is None and not any(e.kind == "stop" for e in self.plan.events):
            raise ExperimentError("run() needs a plan with an end; use advance(n) for an open-ended one")
        if self.plan.is_evaluation(self.learner.t):
            self._arrive()
        while not self.stopped:
            self.advance()
        if self._exception is not None:
            raise self._exception
        return self

    def train(self, n: int) -> int:
        """Take up to `n` steps, through evaluations and changes; fewer if the run stops. Returns
        the steps taken."""
        done = 0
        while done < n and not self.stopped:
            done += self.advance(n - done)
        return done

    def advance(self, n: int | None = None) -> int:
        """Take at most `n` steps (None: up to the next evaluation or change), stopping after an
        evaluation step or a change, and carry out what is due there. Returns the steps taken."""
        if self.stopped:
            return 0
        t = self.learner.t
        stop = self.plan.next_stop(t)
        k = (stop - t) if stop is not None else n
        if k is None:
            raise ExperimentError("advance() on an open-ended plan needs a step count")
        if n is not None:
            k = min(k, n)
        if k <= 0:
            return 0
        started = time.perf_counter()
        try:
            self.learner.step(k)
            if self.stop_on_divergence:
                self.learner.check()
        except (ArithmeticError, RuntimeError) as exc:  # vmc.DivergenceError is a RuntimeError
            self.error, self._exception, self.stopped = first_line(exc), exc, True
            return k
        self.step_seconds += 0.2 * ((time.perf_counter() - started) / k - self.step_seconds)
        if self.progress is not None:
            self.progress(self.learner.t, self.plan.steps)
        if self.learner.t == stop:
            self._arrive()
        return k

    def resume(self) -> None:
        """Go on past a "stop" of the plan (not past its end, nor after an error)."""
        if self.error is None and not (self.plan.steps is not None and self.learner.t >= self.plan.steps):
            self.stopped = False

    def learn_at(self, target_xyz) -> None:
        """One learning step at a placed target (vmc.Learner.learn_at), then what is due there."""
        self.learner.learn_at(target_xyz)
        if self.plan.is_evaluation(self.learner.t) or self.plan.events_at(self.learner.t):
            self._arrive()

    def batch(self, seconds: float) -> int:
        """How many steps take about `seconds`, by the measured step time (at least 1)."""
        return max(1, int(seconds / self.step_seconds))

    def _arrive(self) -> None:
        """What is due after learner.t steps: measure, make the changes (measuring after), stop."""
        t = self.learner.t
        events = self.plan.events_at(t)
        measure = self.plan.is_evaluation(t)
        if measure and (events or self.wants_evaluation is None or self.wants_evaluation(t)):
            self.evaluate()
        for event in events:
            if event.kind == "stop":
                self.stopped = True
            else:
                event.apply(self.learner)
            if self.on_event is not None:
                self.on_event(event)
            if event.kind != "stop":
                self.evaluate()
        if t == self.plan.steps:
            self.stopped = True
