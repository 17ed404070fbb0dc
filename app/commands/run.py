"""Run, Pause, Step and the speed (the Learn tab's first row): training the current network.

Run trains to t_max and pauses there; at or past t_max it goes on until Pause. Step takes learning
steps now, under the lock; the speed is learning steps per second while running (None: as fast as
it goes).
"""

from __future__ import annotations


class RunCommands:
    """Run, Pause, Step and the speed of the session (a part of `app.session.Session`)."""

    def step(self, n: int = 1) -> None:
        """Take n learning steps now (the Step button)."""
        with self._exclusive():
            self._learn(int(n), resume=True)

    def run(self) -> None:
        with self._lock:
            if not self._running:
                self._done.clear()  # the rate of this run, not one averaged over the pause before it
            self._driver.resume()  # past a stop of the plan (a book run goes on where it was)
            self._run_to_t_max()
            self._running = True
            self._message = ""
        self._wake.set()

    def _run_to_t_max(self) -> None:
        """Run trains to t_max and pauses there; from t_max on it goes on until Pause (lock held)."""
        t_max = self._schedules.end_step
        plan = self._driver.plan.stopping_at(t_max if self.learner.t < t_max else None)
        if plan != self._driver.plan:
            self._follow_plan(plan)

    def pause(self) -> None:
        with self._exclusive():
            self._running = False  # a book run resumes where it was on the next Run

    def set_speed(self, steps_per_second: float | None) -> None:
        """Learning steps per second while running; None (or inf) = as fast as it goes."""
        if steps_per_second is not None and not steps_per_second > 0:
            raise ValueError(f"speed must be > 0 steps/s, got {steps_per_second}")
        with self._exclusive():
            self._speed = None if steps_per_second in (None, float("inf")) else float(steps_per_second)
