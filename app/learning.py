"""How the session's learner learns: the session's thread, and the hooks through which every step
reaches the plot, its marks, the steps/s readout and the message line.

While running, the thread follows the run in the learner process (`_follow`: the mirror is kept up
to date by `Session._on_state`); without a learner process it trains here, in small batches under
the lock (`_learn`, also what Step does). The driver of vmc.experiments.protocol calls back into
`_evaluate` (a point of the error plot; a point that is not finite stops learning) and `_on_event`
(the plan changed the world); `_stopped` says why a run ended.
"""

from __future__ import annotations

import time

from vmc import Learner
from vmc.experiments.protocol import Event, Plan

from .trainer import evaluation, not_finite

RATE_SECONDS = 1.5  # the steps/s readout averages over this long


class Learning:
    """The session's thread and the hooks of its training (a part of `app.session.Session`)."""

    def _loop(self) -> None:
        while not self._stop.is_set():
            if not self._running:
                self._wake.wait(0.1)
                self._wake.clear()
                continue
            if self._link.enabled:
                self._follow()
                continue
            speed = self._speed
            if speed is None:
                n = self._driver.batch(self.batch_seconds)
            else:
                n = max(1, int(round(speed * 0.05)))
            started = time.perf_counter()
            with self._lock:
                if self._running:
                    self._learn(n)
            if speed is not None:
                self._wake.wait(max(0.0, n / speed - (time.perf_counter() - started)))
                self._wake.clear()
            else:
                time.sleep(0)  # let the push loop and GUI callbacks have the interpreter

    def _follow(self) -> None:
        """Keep a run going in the learner process and the mirror up to date with it."""
        if not self._link.started:
            self._note = "the learner process starts"  # about a second (its imports)
            self._link.start(self._lock, lambda: not self._stop.is_set())
        with self._lock:
            if self._running and not self._link.running and self._link.enabled and self._link.started:
                self._start_run()
        self._link.follow(self._lock)

    def _learn(self, n: int, resume: bool = False) -> None:
        """Take n steps by the plan, through its evaluations and changes (lock held). `resume`: past
        a stop of the plan (the Step button), not past its end."""
        if resume:
            self._driver.resume()
        steps = self._driver.train(n)
        if steps:
            self._after_steps(steps)
        if self._driver.error is not None or self._driver.stopped:
            self._stopped(self._driver.error)

    def _stopped(self, error: str | None = None) -> None:
        """The plan ended or stopped, or an error stopped learning (lock held)."""
        self._running = False
        plan = self._driver.plan
        if error is not None:
            self._message = f"learning stopped: {error}"
        elif plan.name == "book" and self.learner.t >= plan.steps:
            book = f" (the book, Fig. {self._book_scene}: ≈ 0.0004 after 2 at 6000)" if self._book_scene else ""
            self._message = "book run done: " + self.history.summary(plan.quoted) + book
        elif plan.steps is None and self.learner.t == self._schedules.end_step:
            self._message = (f"reached t_max = {self.learner.t}: paused. Run keeps going past it "
                             f"(the schedules hold their final values), until Pause")
        else:
            self._message = f"paused at step {self.learner.t}, as planned"
        if error is not None or (plan.steps is not None and self.learner.t >= plan.steps):
            self._follow_plan(Plan(eval_every=self.eval_every))  # Run goes on from here, open-ended

    @property
    def _throttled(self) -> bool:
        """Running as fast as it goes without a plan: evaluations for the plot no more often than it
        can show them (EVAL_PERIOD, and every 1000 steps): each costs as much as a few steps."""
        plan = self._driver.plan  # open-ended but for the pause at t_max
        return self._running and self._speed is None and plan.steps is None and all(
            e.kind == "stop" for e in plan.events)

    def _wants_evaluation(self, t: int) -> bool:
        return not self._throttled or self._throttle(t)

    def _after_steps(self, k: int = 1) -> None:
        self._total += k
        self._note = ""  # the run has started, whatever held it up
        now = time.perf_counter()
        self._done.append((now, self._total))
        # Kept by age, not by count: states come 20 to some hundred times a second (evaluations,
        # batches in this process), and the readout must still span its RATE_SECONDS.
        while self._done[0][0] < now - 2 * RATE_SECONDS:
            self._done.popleft()
        self._announce_alarms()

    def _announce_alarms(self) -> None:
        """Mark and say when fast re-learning noticed a change in the network shown (lock held)."""
        rl = self.learner.relearn
        if rl is None or len(rl.alarms) <= self._alarms_seen:
            return
        new, self._alarms_seen = rl.alarms[self._alarms_seen:], len(rl.alarms)
        for k, step in new:
            if k == 0:
                self.history.mark(step, "noticed")
                self._message = alarm_text(rl, 0, step)

    def _on_event(self, event: Event) -> None:
        """The driver's hook: the plan changed the world (or stopped) at this step (lock held)."""
        self._changed(event.kind, event.at)

    def _changed(self, kind: str, t: int) -> None:
        """Mark a change of the world on the plot; an arm change redraws the arm (lock held)."""
        if kind in ("extend", "restore"):
            self._arm_version += 1
            self.history.mark(t, kind)
        elif kind == "shift":
            self.history.mark(t, "camera")

    def _evaluate(self, learner: Learner) -> None:
        """The driver's evaluation hook: a point of the error plot (vmc.experiments.protocol.Driver). A point that
        is not finite is divergence: not plotted, learning stops and the message line says so."""
        point = evaluation(learner, self.eval_targets)
        problem = not_finite(learner, point)
        if problem is None:
            self.history.add(*point)
            return
        self._driver.error, self._driver.stopped = problem, True
        self._running = False
        self._message = f"learning stopped: {problem}"

    def _rate(self) -> float:
        if not self._running or len(self._done) < 2:
            return 0.0
        t1, n1 = self._done[-1]
        # Over the last RATE_SECONDS: a readout that follows a change of speed within a second or two.
        t0, n0 = next((t, n) for t, n in self._done if t >= t1 - RATE_SECONDS)
        if time.perf_counter() - t1 > 1.0 or t1 <= t0:
            return 0.0
        return (n1 - n0) / (t1 - t0)


def alarm_text(relearn, k: int, step: int) -> str:
    """What the change detector of network k said at its alarm at `step`, in words."""
    verdict = int(relearn.verdict[k])
    kind = {1: "a camera moved", -1: "the arm changed"}.get(verdict, "a change of unknown kind")
    how = " (epipolar test)" if verdict else ""
    return (f"the cameras noticed a change at step {step}: {kind}{how}; fast re-learning for "
            f"{relearn.config.duration} steps")
