"""Numbers in words for the page: durations, speeds and errors, the same wherever they are shown
(the progress line, the message line, the reach feedback, the labels of the 3-D scene)."""

from __future__ import annotations

import math


def duration_text(seconds: float) -> str:
    """ "40 s", "3 min", "1.5 h"."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def speed_text(speed: float | None) -> str:
    """A speed in words: "178 steps/s", or "max (as fast as the learner goes)" for None."""
    if speed is None:
        return "max (as fast as the learner goes)"
    return f"{speed:,.0f} steps/s" if speed >= 10 else f"{speed:.2g} steps/s"


def error_text(x: float) -> str:
    """An error (length units) to three significant figures in plain decimals: 0.0181, 0.00423,
    0.000271 (four decimals read 0.0003 for 0.000271 and 0.0001 for anything smaller); words for a
    value that is not finite (divergence)."""
    if not math.isfinite(x):
        return "not finite (diverged)"
    if x == 0:
        return "0"
    digits = max(0, 2 - math.floor(math.log10(abs(x))))
    if digits > 12:
        return f"{x:.2e}"
    return f"{x:.{digits}f}"
