"""The panel's fixed top, above the tabs: where the run is and one message line.

The progress line says the step of t_max, the state (steps/s, time left, paused, done), the latest
errors and when they were measured, and the arm; a progress bar shows t of t_max. Below it, the
message line, whose text the panel chooses (`Panel._message_line`: a refused input, what a
command did, the reach feedback).
"""

from __future__ import annotations

import math


class TopLines:
    """The fixed top's text as one string (`.content`): the progress line, then the message line."""

    def __init__(self, progress, message):
        self.progress, self.message = progress, message

    @property
    def content(self) -> str:
        return self.progress.content + "\n\n" + self.message.content


class FixedTop:
    """The progress line, its bar and the message line, shown above every tab."""

    def __init__(self, gui):
        self.progress = gui.add_markdown("starting…")
        self.progress_bar = gui.add_progress_bar(0.0, color="blue")
        self.message = gui.add_markdown(" ")
        self.status = TopLines(self.progress, self.message)

    def show(self, snap, message: str) -> None:
        self.progress.content = progress_line(snap)
        self.progress_bar.value = 100.0 * min(1.0, snap.t / snap.schedules.end_step)
        self.message.content = message


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def progress_line(snap) -> str:
    """Two lines: step of t_max, state, steps/s and time left; the latest errors and when measured."""
    t_max = snap.schedules.end_step
    head = f"**step {snap.t} of {t_max}**"
    if snap.running:
        state = f"{snap.rate:,.0f} steps/s" if snap.rate > 0 else "starting…"
        if snap.t < t_max and snap.rate > 0:
            state += f" · {_duration((t_max - snap.t) / snap.rate)} left"
        elif snap.t >= t_max:
            state += " · past t_max, until Pause"
    else:
        state = "done: at t_max" if snap.t == t_max else ("paused" if snap.t < t_max else "paused, past t_max")
    steps, gross, corrected = snap.history
    arm = f"{snap.robot}, seed {snap.seed}" + (", last segment extended" if snap.extended else "")
    if len(steps):
        errors = (f"error {error_text(gross[-1])} after the gross move, {error_text(corrected[-1])} after 1 correction "
                  f"(at step {int(steps[-1])})")
    else:
        errors = "no error measured yet"
    return f"{head} · {state}  \n{errors} · {arm}"


def error_text(x: float) -> str:
    """An error for the page: four decimals, or words for a value that is not finite (divergence)."""
    return f"{x:.4f}" if math.isfinite(x) else "not finite (diverged)"
