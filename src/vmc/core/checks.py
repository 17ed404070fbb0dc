"""The errors vmc raises for bad input, and the checks that raise them: a leaf module (no vmc imports).

Every refusal is one line naming the value and what is allowed (`ConfigError` for a
configuration, `ExperimentError` for an experiment's setting); `first_line` turns any exception
into one such line for a message.
"""

from __future__ import annotations

import math

import numpy as np


class ConfigError(ValueError):
    """An impossible configuration value; the message names the field and the allowed range."""


class ExperimentError(ValueError):
    """An impossible experiment setting (e.g. an extension step beyond the run)."""


def number(name: str, value, *, minimum: float | None = None, positive: bool = False, integer: bool = False,
           maximum: float | None = None, error: type[Exception] = ConfigError) -> float | int:
    """`value` as a float (an int with `integer`), or `error` naming `name` and the allowed range.

    Refused: non-numbers (bool too), NaN and ±inf, fractions where `integer`, values not > 0
    where `positive`, below `minimum` or above `maximum`.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise error(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise error(f"{name} must be finite, got {value!r}")
    if integer and int(value) != value:
        raise error(f"{name} must be a whole number, got {value!r}")
    if positive and not value > 0:
        raise error(f"{name} must be > 0, got {value!r}")
    if minimum is not None and value < minimum:
        raise error(f"{name} must be >= {minimum}, got {value!r}")
    if maximum is not None and value > maximum:
        raise error(f"{name} must be <= {maximum}, got {value!r}")
    return int(value) if integer else float(value)


def first_line(exc: BaseException) -> str:
    """The first line of an exception's message (its type's name if it has none)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
