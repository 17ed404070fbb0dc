"""The live error plot of the panel: what uPlot is given (series, scales, axes, data) for a snapshot.

The x-axis spans the run, 0 to t_max (further only once the run goes on past t_max), so a run
fills the plot as it goes instead of squashing its start against the left edge. Two guide lines
show where the run ends (t_max, vertical) and what the book reached there (Fig. 11.7,
horizontal). The legend lists the series that exist: the arm-change and alarm marks join it only
once there is one. An extension and a restoring at the same step stay visible together: the
first is a ring, the second a dot inside it.
"""

from __future__ import annotations

import math

import numpy as np

# Fig. 11.7: about 0.06 % of the work space's length (0.7) at the end of the book's run, ≈ 0.0004.
BOOK_FINAL_ERROR = 0.0004

_LINES = (
    {"label": "after the gross move", "stroke": "#e8891a", "width": 1.5, "spanGaps": True},
    {"label": "after 1 correction", "stroke": "#1e9e3c", "width": 1.5, "spanGaps": True},
    {"label": f"book's final ≈ {BOOK_FINAL_ERROR:g}", "stroke": "#888", "width": 1, "dash": [5, 4],
     "spanGaps": True},
)


def _points(label, size, stroke, fill):
    return {"label": label, "stroke": stroke, "width": 0, "paths": None,
            "points": {"show": True, "size": size, "stroke": stroke, "fill": fill, "width": 2}}


# Marks, drawn on the curve after one correction ("camera" and "noticed" on the gross curve), the
# larger rings first so that a dot at the same step stays visible inside.
MARKS = {
    "extend": (_points("segment extended", 13, "#d62728", "rgba(255,255,255,0)"), 2),
    "restore": (_points("segment restored", 6, "#444", "#444"), 2),
    "camera": (_points("camera moved", 12, "#3c78c8", "rgba(255,255,255,0)"), 1),
    "noticed": (_points("change noticed", 6, "#8e44ad", "#8e44ad"), 1),
}
MARK_KINDS = tuple(MARKS)  # "noticed": fast re-learning's change alarm


def y_range(*values) -> tuple[float, float]:
    """From a little below the smallest finite positive value to the decade above the largest (the
    top labelled; the bottom not a decade, whose label uPlot would print as "0" below 0.001)."""
    v = np.concatenate([np.ravel(np.asarray(a, float)) for a in values])
    v = v[np.isfinite(v) & (v > 0)]
    if not len(v):
        return 1e-4, 1.0
    return 0.8 * float(v.min()), 10.0 ** math.ceil(math.log10(v.max()))


def plot_spec(snap) -> dict:
    """{"data", "series", "scales"} for the snapshot: the props of the panel's uPlot.

    uPlot draws a NaN of a line as a fall to the bottom, so the lines get no NaN: the vertical
    t_max guide (two rows at x = t_max, the curves interpolated there) is drawn once the run has
    reached t_max; before, t_max is the plot's right edge. Marks are points, for which NaN is none.
    """
    steps, gross, corrected = (np.asarray(a, float) for a in snap.history)
    t_max = snap.schedules.end_step
    kinds = [k for k in MARK_KINDS if any(kind == k for _, kind in snap.marks)]
    lo, hi = y_range(gross, corrected, BOOK_FINAL_ERROR)
    reached = len(steps) > 0 and steps[0] <= t_max <= steps[-1]
    at = int(np.searchsorted(steps, t_max, side="right"))
    rows = [at, at] if reached else []

    def with_guide_rows(column, values):
        return np.insert(column, rows, values) if rows else column

    x = with_guide_rows(steps, [t_max, t_max])
    columns = [with_guide_rows(gross, [np.interp(t_max, steps, gross)] * 2) if reached else gross,
               with_guide_rows(corrected, [np.interp(t_max, steps, corrected)] * 2) if reached else corrected,
               np.full(len(x), BOOK_FINAL_ERROR)]
    guide = np.full(len(x), np.nan)
    if reached:
        guide[at:at + 2] = lo, hi
    columns.append(guide)
    for kind in kinds:
        column = np.full(len(steps), np.nan)
        curve = (gross, corrected)[MARKS[kind][1] - 1]
        for step, k in snap.marks:
            if k != kind:
                continue
            # On the first point after the change (the evaluation right after it, or the next one
            # for an alarm, which comes between evaluations).
            idx = np.flatnonzero(steps == step)
            idx = idx[-1:] if len(idx) else np.flatnonzero(steps > step)[:1]
            if len(idx):
                column[idx[0]] = curve[idx[0]]
        columns.append(with_guide_rows(column, [np.nan, np.nan]))
    edge = "" if reached else " (the right edge)"
    series = ({"label": "step"},) + _LINES + (
        {"label": f"t_max = {t_max}{edge}", "stroke": "#555", "width": 1.5, "dash": [3, 3]},) + tuple(
        MARKS[k][0] for k in kinds)
    right = max(t_max, float(steps[-1]) if len(steps) else 0.0)
    scales = {"x": {"time": False, "auto": False, "range": [0, right]},
              "y": {"distr": 3, "auto": False, "range": [lo, hi]}}
    return {"data": (x, *columns), "series": series, "scales": scales}


AXES = ({"label": "learning step t", "labelSize": 18, "size": 34},
        {"label": "mean error (length units)", "labelSize": 18, "size": 56, "ticks": {"show": False}})
LEGEND = {"show": True, "live": False}
PADDING = (14, 28, 0, 0)  # room above the top tick's label and right of the last one ("10,000"), else cut in half
