"""The live error plot of the panel: what uPlot is given (series, scales, axes, data) for a snapshot.

What a TensorBoard user expects of a training curve:

- the x-axis spans the run, 0 to t_max, so a run fills the plot as it goes; past t_max it grows
  in steps of half a t_max (`x_right`), so the curve keeps at least two thirds of the width and is
  never squashed against the left edge; a mark at t_max (Extend pressed there) gets room too;
- the y-axis is logarithmic, its ticks placed and labelled here (`log_ticks`: 0.01, 10⁻³, 10⁻⁴ —
  uPlot's own labels print anything below 0.001 as "0");
- three curves: the error after the gross move, after one and after two corrections; the book's
  ≈ 0.0004 (Fig. 11.7 / 11.9) is an error after two corrections in the book's own set-up, so its
  dashed line is drawn only there (the bundled arms in the book's scene), beside that curve;
- the previous network's curve (after one correction) stays, faint, when a new one starts (another
  robot, seed or options, a loaded map), to compare runs; a legend click hides any series;
- marks where the world changed: a red ring where the segment was extended, a dark dot where it
  was restored (both visible at the same step), a blue ring where a camera moved, a purple dot
  where fast re-learning noticed a change; the legend lists only the series that exist.

uPlot draws a NaN of a line as a fall to the bottom; +inf it leaves out (a point off the canvas,
which the canvas ignores), so every gap here is GAP = +inf: each series has values only on its own
rows of the shared x column, and lines run from one of their points to the next across the others.
"""

from __future__ import annotations

import math

import numpy as np

# Fig. 11.7: about 0.06 % of the work space's length (0.7) at the end of the book's run, ≈ 0.0004,
# after two corrections (docs/model.md §5); Fig. 11.9 gives the same for the 5-joint arm.
BOOK_FINAL_ERROR = 0.0004
GAP = math.inf  # "no point" in a uPlot series (see the module's docstring)

GROSS, ONE, TWO = "#e8891a", "#1e9e3c", "#2f6fd0"
_CURVES = (
    {"label": "after the gross move", "stroke": GROSS, "width": 1.5},
    {"label": "after 1 correction", "stroke": ONE, "width": 1.5},
    {"label": "after 2 corrections", "stroke": TWO, "width": 1.5},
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

_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def decade_label(exponent: int) -> str:
    """1000, 1, 0.1, 0.01 in decimals; 10⁻³ and below as powers (uPlot's own labels say "0")."""
    if exponent >= -2:
        return f"{10.0 ** exponent:g}"
    return "10" + str(exponent).translate(_SUPERSCRIPT)


def log_ticks(lo: float, hi: float) -> tuple[list[float], list[str]]:
    """Tick positions in [lo, hi] on a log axis, with labels: every decade labelled, 2..9 times a
    decade as unlabelled grid lines."""
    splits, labels = [], []
    for exponent in range(math.floor(math.log10(lo)), math.ceil(math.log10(hi)) + 1):
        for k in range(1, 10):
            value = k * 10.0 ** exponent
            if lo * (1 - 1e-9) <= value <= hi * (1 + 1e-9):
                splits.append(float(f"{value:.12g}"))
                labels.append(decade_label(exponent) if k == 1 else "")
    return splits, labels


def y_range(*values) -> tuple[float, float]:
    """From a step of 1, 2, 5 × 10^k a little below the smallest finite positive value to the decade
    above the largest: the range (and with it the ticks, and uPlot's chart) changes only when the
    curve crosses such a step, a few times in a run, not at every point."""
    v = np.concatenate([np.ravel(np.asarray(a, float)) for a in values] or [np.zeros(0)])
    v = v[np.isfinite(v) & (v > 0)]
    if not len(v):
        return 1e-4, 1.0
    below = 0.8 * float(v.min())
    exponent = math.floor(math.log10(below))
    lo = max(k * 10.0 ** exponent for k in (1, 2, 5) if k * 10.0 ** exponent <= below * (1 + 1e-12))
    return float(f"{lo:.12g}"), 10.0 ** math.ceil(math.log10(v.max()))


def x_right(t_max: float, last: float, mark_at_end: bool = False) -> float:
    """The x-axis' right end: t_max while the run is within it (and no mark sits at t_max, which
    the edge would cut in half); beyond, the next multiple of t_max / 2 past the last point, so the
    axis grows in steps and the curve keeps at least two thirds of the width."""
    if last < t_max or (last == t_max and not mark_at_end):
        return float(t_max)
    half = t_max / 2
    return float(half * (math.floor(last / half) + 1))


def plot_spec(snap) -> dict:
    """{"data", "series", "scales", "axes"} for the snapshot: the props of the panel's uPlot."""
    steps, gross, once, twice = (np.asarray(a, float) for a in snap.history)
    t_max = float(snap.schedules.end_step)
    marks = [(s, k) for s, k in snap.marks]
    kinds = [k for k in MARK_KINDS if any(kind == k for _, kind in marks)]
    last = max([float(steps[-1])] if len(steps) else [0.0])
    last_mark = max([float(s) for s, _ in marks], default=-1.0)
    right = x_right(t_max, max(last, last_mark), mark_at_end=last_mark >= t_max)
    book = snap.book_scene is not None

    columns: list[list[np.ndarray]] = []  # per series, its values on each block of rows
    blocks: list[np.ndarray] = []  # the x values of each block

    def block(x, values: dict) -> None:
        """Rows at x, with `values` {series index: column}; GAP in every other series."""
        blocks.append(np.asarray(x, float))
        for i in range(len(series)):
            columns[i].append(np.asarray(values[i], float) if i in values else np.full(len(x), GAP))

    series = [dict(s) for s in _CURVES]
    if book:
        series.append({"label": f"book (Fig. {snap.book_scene}), 2 corrections",
                       "stroke": "#777", "width": 1, "dash": [5, 4]})
    guide = len(series)
    series.append({"label": f"t_max = {t_max:g}", "stroke": "#555", "width": 1.5, "dash": [3, 3]})
    previous = None
    if snap.previous is not None:
        label, history = snap.previous
        px, py = np.asarray(history[0], float), np.asarray(history[2], float)
        keep = px <= right
        if keep.sum() >= 2:
            previous = len(series)
            series.append({"label": f"{label} (1 correction)", "stroke": "rgba(30,158,60,0.35)", "width": 1.5,
                           "dash": [6, 3]})
    first_mark = len(series)
    series.extend(MARKS[k][0] for k in kinds)
    columns.extend([] for _ in series)

    mark_columns = {}
    for j, kind in enumerate(kinds):
        column = np.full(len(steps), GAP)
        curve = (gross, once)[MARKS[kind][1] - 1]
        for step, k in marks:
            if k != kind:
                continue
            # On the first point after the change (the evaluation right after it, or the next one
            # for an alarm, which comes between evaluations).
            idx = np.flatnonzero(steps == step)
            idx = idx[-1:] if len(idx) else np.flatnonzero(steps > step)[:1]
            if len(idx):
                column[idx[0]] = curve[idx[0]]
        mark_columns[first_mark + j] = column
    block(steps, {0: gross, 1: once, 2: twice, **mark_columns})
    if previous is not None:
        block(px[keep], {previous: py[keep]})
    lo, hi = y_range(gross, once, twice, BOOK_FINAL_ERROR if book else (),
                     py[keep] if previous is not None else ())
    if last >= t_max:  # the vertical guide at t_max, once the run has reached it
        block([t_max, t_max], {guide: [lo, hi]})
    if book:  # the book's level across the whole plot
        block([0.0, right], {3: [BOOK_FINAL_ERROR, BOOK_FINAL_ERROR]})

    x = np.concatenate(blocks)
    order = np.argsort(x, kind="stable")
    data = (x[order],) + tuple(np.concatenate(c)[order] for c in columns)
    splits, labels = log_ticks(lo, hi)
    axes = ({"label": "learning step t", "labelSize": 18, "size": 34},
            {"label": "mean error (length units)", "labelSize": 18, "size": 56, "ticks": {"show": False},
             "splits": splits, "values": labels})
    scales = {"x": {"time": False, "auto": False, "range": [0, right]},
              "y": {"distr": 3, "auto": False, "range": [lo, hi]}}
    return {"data": data, "series": ({"label": "step"},) + tuple(series), "scales": scales, "axes": axes}


LEGEND = {"show": True, "live": False}
PADDING = (14, 28, 0, 0)  # room above the top tick's label and right of the last one ("10,000"), else cut in half
