"""The live curve as files a browser downloads (the Learn tab's "Download the curve"): a CSV of
every point and a PNG of the plot, both made from a snapshot, as the plot shows it.

The CSV has a line per evaluation — the step and the error after the gross move, after one and
after two corrections — and an `event` column naming what changed the world at that point
(extend, restore, camera, noticed), after comment lines (#) saying which network it is. The PNG is
drawn with matplotlib (a dependency of vmc) in the plot's colours, log scale, with the same marks,
the t_max line, the book's line where it applies and the previous network's curve.
"""

from __future__ import annotations

import io

import numpy as np

from .error_plot import BOOK_FINAL_ERROR, GROSS, MARKS, ONE, TWO, x_right

_MARK_STYLE = {"extend": ("o", "none", "#d62728", 9), "restore": ("o", "#444", "#444", 4),
               "camera": ("o", "none", "#3c78c8", 8), "noticed": ("o", "#8e44ad", "#8e44ad", 4)}


def file_stem(snap) -> str:
    """`vmc-arm3-seed0-step3000`: a name for the files of this snapshot."""
    robot = "".join(c if c.isalnum() or c in "-_" else "-" for c in snap.robot)
    return f"vmc-{robot}-seed{snap.seed}-step{snap.t}"


def _events(steps: np.ndarray, marks) -> list[str]:
    """The marks' kinds on the rows the plot puts them on (the first point at or after the change)."""
    events = [[] for _ in steps]
    for step, kind in marks:
        at = np.flatnonzero(steps == step)
        at = at[-1:] if len(at) else np.flatnonzero(steps > step)[:1]
        if len(at):
            events[at[0]].append(kind)
    return ["+".join(e) for e in events]


def curve_csv(snap) -> bytes:
    """The curve as CSV text (UTF-8)."""
    steps, gross, once, twice = (np.asarray(a, float) for a in snap.history)
    out = io.StringIO()
    out.write(f"# vmc live curve: {snap.robot}, seed {snap.seed}, {snap.network}\n")
    out.write(f"# t_max {snap.schedules.end_step:g}; mean error (length units) on fresh targets, learning off\n")
    out.write("step,after_gross_move,after_1_correction,after_2_corrections,event\n")
    for row in zip(steps, gross, once, twice, _events(steps, snap.marks)):
        out.write(f"{int(row[0])},{row[1]:.6g},{row[2]:.6g},{row[3]:.6g},{row[4]}\n")
    return out.getvalue().encode()


def curve_png(snap, dpi: int = 150) -> bytes:
    """The plot as a PNG image."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    steps, gross, once, twice = (np.asarray(a, float) for a in snap.history)
    t_max = float(snap.schedules.end_step)
    fig = Figure(figsize=(8, 4.5), dpi=dpi, layout="constrained")
    ax = fig.add_subplot()
    if snap.previous is not None:
        label, history = snap.previous
        ax.plot(history[0], history[2], color=ONE, alpha=0.35, ls="--", lw=1.5, label=f"{label} (1 correction)")
    for y, color, label in ((gross, GROSS, "after the gross move"), (once, ONE, "after 1 correction"),
                            (twice, TWO, "after 2 corrections")):
        ax.plot(steps, y, color=color, lw=1.5, label=label)
    if snap.book_scene is not None:
        ax.axhline(BOOK_FINAL_ERROR, color="#777", ls=(0, (5, 4)), lw=1,
                   label=f"book, Fig. {snap.book_scene}: ≈ {BOOK_FINAL_ERROR:g} after 2 corrections")
    ax.axvline(t_max, color="#555", ls=(0, (3, 3)), lw=1.2, label=f"t_max = {t_max:g}")
    for kind in MARKS:
        at = [s for s, k in snap.marks if k == kind]
        if not at:
            continue
        curve = (gross, once)[MARKS[kind][1] - 1]
        idx = [i for i in (np.flatnonzero(steps >= s)[:1] for s in at) if len(i)]
        marker, face, edge, size = _MARK_STYLE[kind]
        ax.plot(steps[np.concatenate(idx)] if idx else [], curve[np.concatenate(idx)] if idx else [], ls="none",
                marker=marker, mfc=face, mec=edge, ms=size, mew=2, label=MARKS[kind][0]["label"])
    last = float(steps[-1]) if len(steps) else 0.0
    ax.set_xlim(0, x_right(t_max, max([last] + [float(s) for s, _ in snap.marks]),
                           mark_at_end=any(s >= t_max for s, _ in snap.marks)))
    ax.set_yscale("log")
    ax.set_xlabel("learning step t")
    ax.set_ylabel("mean error (length units)")
    ax.set_title(f"{snap.robot}, seed {snap.seed}: step {snap.t}", fontsize=10)
    ax.grid(True, which="both", color="#e6e6e6", lw=0.6)
    ax.legend(fontsize=7, loc="upper right")
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    return buffer.getvalue()
