"""The foundation every other layer stands on: errors and number checks, limits, threads, schedules.

Holds `checks` (the errors vmc raises for bad input and the one-line checks that raise them),
`limits` (what this machine and this process can hold, checked before allocating), `threads`
(one BLAS thread; independent networks split among threads), `schedules` (the decay
x(t) = x_i (x_f / x_i)^(t / t_max) of ε, ε', σ, σ') and `trig` (sine and cosine as plain arithmetic,
for the compiled code to compile).

May import: nothing of vmc (the standard library and NumPy only).
"""

from .checks import ConfigError, ExperimentError, first_line, number
from .limits import LimitError
from .schedules import SCHEDULE_NAMES, Schedule, Schedules

__all__ = ["ConfigError", "ExperimentError", "LimitError", "SCHEDULE_NAMES", "Schedule", "Schedules",
           "first_line", "number"]
