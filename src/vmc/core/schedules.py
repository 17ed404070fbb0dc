"""The schedules of learning: x(t) = x_i (x_f / x_i)^(t / t_max) for ε, ε', σ and σ' (docs/model.md).

`Schedule` is one of them, `Schedules` the four; `SCHEDULE_NAMES` their names, the one list the
command line, the TOML file and the app read.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import limits
from .checks import ConfigError, number

# ε, ε' (step sizes of the input and output maps), σ, σ' (their neighbourhood widths).
SCHEDULE_NAMES = ("eps", "eps_out", "sigma", "sigma_out")


@dataclasses.dataclass(frozen=True)
class Schedule:
    """x(t) = x_i (x_f / x_i)^(t / t_max), held at x_f past t_max (docs/model.md §4).

    Both values 0 is allowed and means "always 0" (σ' = 0: no cooperation).
    """

    initial: float
    final: float
    t_max: float = 10_000
    name: str = "schedule"

    def __post_init__(self):
        object.__setattr__(self, "initial", number(f"{self.name} initial", self.initial, minimum=0))
        object.__setattr__(self, "final", number(f"{self.name} final", self.final, minimum=0))
        object.__setattr__(self, "t_max", number(f"{self.name} t_max", self.t_max, positive=True))
        for end in ("initial", "final"):  # x_f / x_i and 1 / σ² must stay finite and nonzero
            value = getattr(self, end)
            if value and not limits.SCHEDULE_LOW <= value <= limits.SCHEDULE_HIGH:
                raise ConfigError(f"{self.name} {end} must be 0 or between {limits.SCHEDULE_LOW:g} and "
                                  f"{limits.SCHEDULE_HIGH:g} (the rule divides by it), got {value!r}")
        if (self.initial == 0) != (self.final == 0):
            raise ConfigError(
                f"{self.name}: initial and final must both be > 0, or both 0 (got {self.initial}, {self.final})"
            )

    def __call__(self, t) -> float | np.ndarray:
        if isinstance(t, (int, float)):  # the learner's hot path: plain floats, no arrays
            if self.initial == 0:
                return 0.0
            return self.initial * (self.final / self.initial) ** (min(t, self.t_max) / self.t_max)
        if self.initial == 0:
            return 0.0 * np.asarray(t, dtype=float) if np.ndim(t) else 0.0
        frac = np.minimum(np.asarray(t, dtype=float), self.t_max) / self.t_max
        value = self.initial * (self.final / self.initial) ** frac
        return float(value) if np.ndim(value) == 0 else value


def _schedule(name, initial, final, t_max=10_000):
    return Schedule(initial, final, t_max, name)


@dataclasses.dataclass(frozen=True)
class Schedules:
    """The four schedules of docs/model.md §4: ε, ε' (step sizes), σ, σ' (neighbourhood widths)."""

    eps: Schedule = _schedule("eps", 1.0, 0.005)
    eps_out: Schedule = _schedule("eps_out", 0.9, 0.5)
    sigma: Schedule = _schedule("sigma", 3.0, 0.1)
    sigma_out: Schedule = _schedule("sigma_out", 2.0, 0.05)

    def __post_init__(self):
        for field in ("eps", "eps_out"):
            s = getattr(self, field)
            if max(s.initial, s.final) > 1:
                raise ConfigError(f"{field} must lie in [0, 1] (a step size), got {s.initial} -> {s.final}")

    @classmethod
    def from_values(cls, t_max: float = 10_000, **values: float) -> "Schedules":
        """Build from flat values, e.g. eps_initial=1.0, sigma_out_final=0.05; others default."""
        base = cls()
        fields = {}
        for field in SCHEDULE_NAMES:
            current = getattr(base, field)
            fields[field] = Schedule(
                values.pop(f"{field}_initial", current.initial),
                values.pop(f"{field}_final", current.final),
                t_max, field,
            )
        if values:
            raise ConfigError(f"unknown schedule values {sorted(values)}")
        return cls(**fields)

    def at(self, t: float) -> dict[str, float]:
        return {f: getattr(self, f)(t) for f in SCHEDULE_NAMES}

    @property
    def end_step(self) -> int:
        """The first whole learning step at or past t_max (at least 1): where a run to t_max ends."""
        return max(1, math.ceil(self.eps.t_max))

    def with_t_max(self, t_max: float) -> "Schedules":
        return Schedules(*(dataclasses.replace(getattr(self, f), t_max=t_max)
                           for f in SCHEDULE_NAMES))
