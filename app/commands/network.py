"""A new network: Reset (a robot and seed), "Reproduce the book" (Fig. 11.7 live), and the options
beyond the book that shape the next one (the Beyond tab).

The new learner is built outside the lock (the slow part), then installed under it; a seed from the
panel or the command line is checked first (`check_seed`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vmc import ConfigError, Schedules
from vmc.experiments.protocol import Plan

from ..state import Options
from ..words import speed_text

SEED_MAX = 2**32 - 1


class NetworkCommands:
    """Reset, the book's run, and the options of the next network (a part of `app.session.Session`)."""

    def reset(self, robot: str | None = None, seed: int | None = None) -> None:
        """A new network for (robot, seed), t = 0, the current schedules; keeps running if it was."""
        robot = self.robot if robot is None else robot
        seed = self.seed if seed is None else seed
        seed = check_seed(seed)
        learner = self._build(robot, seed)  # slow part, outside the lock
        with self._exclusive():
            self._install(learner, robot, int(seed))
            self._message = f"new network: {robot}, seed {int(seed)}"

    def reproduce_book(self) -> None:
        """Fig. 11.7 live: a fresh network with the book's schedules, extend at 7000, stop at 10 000,
        at the speed chosen (the demo pace shows the jump at 7000 live; max is over in a second)."""
        learner = self._build(self.robot, self.seed, Schedules())
        with self._exclusive():
            self._schedules = learner.config.schedules
            self._install(learner, self.robot, self.seed)
            self._follow_plan(Plan.book(eval_every=self.eval_every))
            self._running = True
            self._done.clear()
            self._message = (f"reproducing the book at {speed_text(self._speed)}: train, extend the last segment at "
                             f"7000, stop at 10 000")

    def set_options(self, **changes) -> Options:
        """Change the options for the next network (sensor=..., pixels=..., noise_px=..., relearn=...,
        input_map=...); ConfigError (one line) for an impossible value, and nothing changes then."""
        with self._lock:
            unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(Options)})
            if unknown:
                raise ConfigError(f"unknown options {unknown}")
            self._options = dataclasses.replace(self._options, **changes)
            self._message = f"the next network (Reset): {self._options.describe()}"
            return self._options


def check_seed(seed) -> int:
    """A seed from the panel or the command line: a whole number in 0..SEED_MAX (ConfigError otherwise)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, float, np.integer, np.floating)):
        raise ConfigError(f"seed must be a whole number, got {seed!r}")
    if not math.isfinite(seed) or seed != int(seed):
        raise ConfigError(f"seed must be a whole number, got {seed}")
    if not 0 <= seed <= SEED_MAX:
        raise ConfigError(f"seed must be in 0..{SEED_MAX}, got {int(seed)}")
    return int(seed)
