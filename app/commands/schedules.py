"""The Schedules tab's command: new schedule values (ε, ε′, σ, σ′ at t = 0 and t_max, and t_max) for
the running learner; a run under way then ends at the new t_max.
"""

from __future__ import annotations

from vmc import ConfigError, Schedules
from vmc.core.schedules import SCHEDULE_NAMES as SCHEDULE_FIELDS


class ScheduleCommands:
    """Changing the schedules of the running learner (a part of `app.session.Session`)."""

    def set_schedules(self, t_max: float | None = None, **values: float) -> Schedules:
        """Change schedule values (eps_initial=..., sigma_out_final=..., t_max=...) of the running learner.

        Raises ConfigError (one line) for an impossible combination; nothing changes then.
        """
        with self._exclusive():
            current = self._schedules
            flat = {f"{f}_{end}": getattr(getattr(current, f), end)
                    for f in SCHEDULE_FIELDS for end in ("initial", "final")}
            unknown = sorted(set(values) - set(flat))
            if unknown:
                raise ConfigError(f"unknown schedule values {unknown}; known: {sorted(flat)}")
            flat.update(values)
            schedules = Schedules.from_values(current.eps.t_max if t_max is None else t_max, **flat)
            self._schedules = schedules
            self.learner.set_schedules(schedules)
            if self._running:
                self._run_to_t_max()  # a new t_max: the run now ends there
            return schedules
