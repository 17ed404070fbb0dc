"""A finished sweep in words and pictures: a summary table per point, a measure against each varied
field, and heat maps of a measure over two fields.

`summary` is Markdown (DIR/summary.md): per point its values, its runs ok / diverged / error, the
median [min, max] over its seeds of the final error, the median movements to each level and, with
a change, the median steps to recover; the reasons of the failed runs below it. It holds no time,
so the same sweep writes the same summary on any engine.

`plot_fields` draws one panel per varied field: every run that finished as a dot (diverged and
failed runs are counted in the title, not drawn), the median per value (per bin for sampled
fields) as a line; log axes where the field was spaced or sampled on a log scale. `plot_heatmap`
draws the median of a measure in cells of two fields (the values of a grid, or six bins of equal
counts for sampled fields), each cell labelled with its median.
"""

from __future__ import annotations

import collections
import json
import math
import re
import warnings
from pathlib import Path

import numpy as np

from .sweep_spec import Axis

BINS = 6  # bins of a sampled field in a heat map or a median line
MAX_LABELLED_CELLS = 144


def _median_text(values: list[float], digits: int = 5) -> str:
    v = np.array([x for x in values if math.isfinite(x)])
    if not len(v):
        return "—"
    return f"{np.median(v):.{digits}f} [{v.min():.{digits}f}, {v.max():.{digits}f}]"


def _cell(v) -> str:
    return v if isinstance(v, str) else json.dumps(v)


def summary(rows: list[dict], fields: list[str], measures: list[str], title: str, command: str = "",
            correction: int = 1, limit: int | None = None) -> str:
    """Markdown: one line per point (the `limit` best by median final error if given)."""
    by_point = collections.defaultdict(list)
    for r in rows:
        by_point[r["point"]].append(r)
    final = f"error_corr{correction}_final"
    moves = [m for m in measures if m.startswith("movements_to_")]
    extra = [m for m in ("steps_to_recover",) if m in measures]
    counts = collections.Counter(r["status"] for r in rows)
    lines = [f"# {title}", ""]
    if command:
        lines += [f"`{command}`", ""]
    lines.append(f"{len(rows)} runs ({len(by_point)} points): {counts['ok']} ok, {counts['diverged']} diverged, "
                 f"{counts['error']} failed. Errors in length units, after {correction} correction(s); "
                 "median [min, max] over the seeds.")
    lines.append("")
    head = ["point", *fields, "ok / diverged / failed", f"{final}", *(f"{m} (median)" for m in moves + extra)]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))
    order = list(by_point)
    if limit is not None and len(order) > limit:
        def score(p):
            v = [r[final] for r in by_point[p] if r["status"] == "ok" and math.isfinite(r[final])]
            return np.median(v) if v else math.inf
        order = sorted(order, key=score)[:limit]
    for p in order:
        runs = by_point[p]
        c = collections.Counter(r["status"] for r in runs)
        ok = [r for r in runs if r["status"] == "ok"]
        cells = [str(p), *(_cell(runs[0][f]) for f in fields), f"{c['ok']} / {c['diverged']} / {c['error']}",
                 _median_text([r[final] for r in ok])]
        for m in moves + extra:
            v = [r[m] for r in ok if math.isfinite(r[m])]
            cells.append(f"{np.median(v):.0f}" if v and len(v) * 2 > len(ok) else "—")
        lines.append("| " + " | ".join(cells) + " |")
    reasons = collections.Counter(r["reason"] for r in rows if r["status"] != "ok")
    if reasons:
        lines += ["", "Runs that did not finish, by reason:", ""]
        lines += [f"- {n} × {reason}" for reason, n in reasons.most_common(10)]
    if moves:
        lines += ["", "A movements median is shown where more than half of the point's runs got there "
                      "within the run (the evaluations' spacing is its resolution)."]
    return "\n".join(lines) + "\n"


def _numeric(values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _positions(axis: Axis, values: list) -> tuple[np.ndarray, list | None, bool]:
    """x positions of the values, the category labels (None for a numeric axis), log scale or not."""
    if _numeric(values):
        x = np.array(values, float)
        return x, None, axis.log and bool(np.all(x > 0))
    labels = list(dict.fromkeys(_cell(v) for v in values))
    return np.array([labels.index(_cell(v)) for v in values], float), labels, False


def _bins(x: np.ndarray, log: bool, distinct_max: int = 12) -> np.ndarray:
    """Bin index of each x: its distinct value where there are few (a grid), else equal-count bins."""
    distinct = np.unique(x)
    if len(distinct) <= distinct_max:
        return np.searchsorted(distinct, x)
    edges = np.quantile(np.log(x) if log else x, np.linspace(0, 1, BINS + 1))
    return np.clip(np.searchsorted(edges, np.log(x) if log else x, side="right") - 1, 0, BINS - 1)


def _name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_")


def plot_fields(rows: list[dict], axes: list[Axis], measure: str, path: Path, title: str) -> None:
    """`measure` against each varied field (one panel each)."""
    from .plots import _pyplot

    plt, _ = _pyplot()
    from matplotlib.ticker import NullFormatter

    n = len(axes)
    cols = min(3, n)
    fig, grid = plt.subplots((n + cols - 1) // cols, cols, figsize=(4.6 * cols, 3.6 * ((n + cols - 1) // cols)),
                             layout="constrained", squeeze=False)
    ok = [r for r in rows if r["status"] == "ok" and math.isfinite(r[measure])]
    y = np.array([r[measure] for r in ok], float)
    not_shown = len(rows) - len(ok)
    positive = len(y) and bool(np.all(y > 0))
    for ax, axis in zip(grid.flat, axes):
        values = [r[axis.field] for r in ok]
        if not values:
            ax.set_title(f"{axis.field}: no finished run", fontsize=9)
            continue
        x, labels, log = _positions(axis, values)
        jitter = 0.0 if labels is None else (np.random.default_rng(0).random(len(x)) - 0.5) * 0.3
        ax.scatter(x + jitter, y, s=8, alpha=0.35, color="tab:blue", linewidths=0)
        b = _bins(x, log)
        centres = [np.median(x[b == i]) for i in np.unique(b)]
        medians = [np.median(y[b == i]) for i in np.unique(b)]
        ax.plot(centres, medians, color="tab:red", lw=1.6, marker="o", ms=3.5, label="median")
        if log:
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(NullFormatter())  # the values' own ticks only
            ax.set_xticks(sorted(set(x)) if len(set(x)) <= 8 else ax.get_xticks(),
                          [f"{v:.3g}" for v in (sorted(set(x)) if len(set(x)) <= 8 else ax.get_xticks())])
        if labels is not None:
            ax.set_xticks(range(len(labels)), labels, rotation=30 if max(map(len, labels)) > 6 else 0,
                          fontsize=8, ha="right" if max(map(len, labels)) > 6 else "center")
        if positive:
            ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.25)
        ax.set_xlabel(axis.field, fontsize=9)
        ax.set_ylabel(measure, fontsize=9)
    for ax in list(grid.flat)[n:]:
        ax.axis("off")
    note = f"; {not_shown} runs not drawn (diverged, failed, or never there)" if not_shown else ""
    fig.suptitle(f"{title}: {measure} per run (dots) and median (red){note}", fontsize=10)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_heatmap(rows: list[dict], a: Axis, b: Axis, measure: str, path: Path, title: str) -> None:
    """The median of `measure` in cells of fields `a` (x) and `b` (y), over everything else."""
    from matplotlib.colors import LogNorm

    from .plots import _pyplot

    plt, _ = _pyplot()
    ok = [r for r in rows if r["status"] == "ok" and math.isfinite(r[measure])]
    cells, ticks = [], []
    for axis in (a, b):
        values = [r[axis.field] for r in rows]
        x, labels, log = _positions(axis, values)
        index = _bins(x, log)
        count = int(index.max()) + 1
        if labels is None:
            ticks.append([f"{np.median(x[index == i]):.3g}" if np.any(index == i) else "" for i in range(count)])
        else:
            ticks.append(labels)
        cells.append(index)
    grid = np.full((len(ticks[1]), len(ticks[0])), np.nan)
    keep = {id(r) for r in ok}
    chosen = np.array([id(r) in keep for r in rows])
    y_all = np.array([r[measure] if id(r) in keep else np.nan for r in rows], float)
    for i in range(len(ticks[0])):
        for j in range(len(ticks[1])):
            sel = chosen & (cells[0] == i) & (cells[1] == j)
            if sel.any():
                grid[j, i] = np.median(y_all[sel])
    fig, ax = plt.subplots(figsize=(1.1 * len(ticks[0]) + 3, 0.7 * len(ticks[1]) + 2.2), layout="constrained")
    finite = grid[np.isfinite(grid)]
    norm = LogNorm(finite.min(), finite.max()) if len(finite) and finite.min() > 0 else None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis_r", norm=norm)
    fig.colorbar(image, ax=ax, label=f"median {measure}")
    ax.set_xticks(range(len(ticks[0])), ticks[0], fontsize=8, rotation=30)
    ax.set_yticks(range(len(ticks[1])), ticks[1], fontsize=8)
    ax.set_xlabel(a.field + (" (bins of equal counts)" if a.part == "sample" else ""))
    ax.set_ylabel(b.field + (" (bins of equal counts)" if b.part == "sample" else ""))
    if grid.size <= MAX_LABELLED_CELLS:
        for (j, i), v in np.ndenumerate(grid):
            ax.text(i, j, "—" if not np.isfinite(v) else f"{v:.3g}", ha="center", va="center", fontsize=7,
                    color="white" if np.isfinite(v) and norm is not None and norm(v) > 0.5 else "black")
    ax.set_title(f"{title}: median {measure} (— : no finished run)", fontsize=10)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plots(rows: list[dict], axes: list[Axis], measures: list[str], out: Path, title: str,
          max_pairs: int = 6) -> list[Path]:
    """Every figure of a sweep: one per measure against the fields, heat maps of the first measure."""
    written = []
    if not axes:
        return written
    for measure in measures:
        path = out / f"fields_{_name(measure)}.png"
        plot_fields(rows, axes, measure, path, title)
        written.append(path)
    pairs = [(axes[i], axes[j]) for i in range(len(axes)) for j in range(i + 1, len(axes))][:max_pairs]
    for a, b in pairs:
        path = out / f"heatmap_{_name(measures[0])}_{_name(a.field)}_{_name(b.field)}.png"
        plot_heatmap(rows, a, b, measures[0], path, title)
        written.append(path)
    return written
