"""Run, Pause, Step and the speed (the Learn tab's first row): training the current network.

Run trains to t_max and pauses there; at or past t_max it goes on until Pause. Step takes learning
steps now, under the lock; the speed is learning steps per second while running (None: as fast as
it goes). The default is DEMO_SPEED: the compiled rule takes the book's 10 000 steps in about a
second, far too fast to watch the lattice unfold or the error jump at the extension; at about
180 steps a second the book's run takes a minute. Each command says what it did in the message line.
"""

from __future__ import annotations

from ..words import duration_text, speed_text

# log10 of the demo pace on the speed slider (2.25): 178 steps/s, the book's 10 000 in 56 s
DEMO_LOG_SPEED = 2.25
DEMO_SPEED = 10.0 ** DEMO_LOG_SPEED


def check_speed(steps_per_second: float | None) -> float | None:
    """A speed in steps/s (> 0, finite) or None / inf (as fast as it goes); ValueError otherwise."""
    if steps_per_second is None or steps_per_second == float("inf"):
        return None
    if isinstance(steps_per_second, bool) or not isinstance(steps_per_second, (int, float)) \
            or not steps_per_second > 0:  # NaN too
        raise ValueError(f"speed must be > 0 steps/s, got {steps_per_second}")
    return float(steps_per_second)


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
            t_max = self._schedules.end_step
            where = (f"to t_max = {t_max:g}" if self.learner.t < t_max else "past t_max, until Pause")
            if self._driver.plan.name == "book":
                where = "the book's run on to 10 000"
            self._message = f"running {where} at {speed_text(self._speed)}"
        self._wake.set()

    def _run_to_t_max(self) -> None:
        """Run trains to t_max and pauses there; from t_max on it goes on until Pause (lock held)."""
        t_max = self._schedules.end_step
        plan = self._driver.plan.stopping_at(t_max if self.learner.t < t_max else None)
        if plan != self._driver.plan:
            self._follow_plan(plan)

    def pause(self) -> None:
        with self._exclusive():
            if self._running:
                self._message = f"paused at step {self.learner.t}: Run goes on from here"
            self._running = False  # a book run resumes where it was on the next Run

    def set_speed(self, steps_per_second: float | None) -> None:
        """Learning steps per second while running; None (or inf) = as fast as it goes."""
        speed = check_speed(steps_per_second)
        with self._exclusive():
            self._speed = speed
            book = "" if speed is None else f": the book's 10 000 steps in {duration_text(10_000 / speed)}"
            self._message = f"speed {speed_text(speed)}{book}"

