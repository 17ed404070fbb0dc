"""Pictures: the learning curve (Fig. 11.7) and the book's Fig. 11.4-11.6 in both camera views.

matplotlib is imported inside each function (with the non-interactive Agg backend), so importing
this module, or running `vmc --help`, costs nothing (it is a dependency of vmc).
"""

from __future__ import annotations

import os
import warnings
from typing import Sequence

import numpy as np

from .curves import BOOK_VALUES, Curve, FigureState

CAMERAS = ("camera 1 (in front of the robot)", "camera 2 (on the robot's left)")
AXIS_COLOURS = ("tab:red", "tab:green", "tab:blue")  # test moves along the box's x, y, z edges


def _pyplot():
    try:
        import matplotlib
    except ImportError:  # a one-line message for the CLI, not a traceback
        raise RuntimeError("pictures need matplotlib: pip install matplotlib (or pass --no-plot)") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    return plt, LineCollection


def plot_curve(curve: Curve, path: str | os.PathLike, title: str | None = None,
               workspace_length: float | None = None) -> None:
    """Log-scale error vs. learning steps: median over seeds, quartile band, min and max, the book's values.

    The right axis is in % of the work space's longest edge (default: the curve's)."""
    plt, _ = _pyplot()
    if workspace_length is None:
        workspace_length = curve.workspace_length
    fig, ax = plt.subplots(figsize=(9, 5.5), layout="constrained")
    step = curve.step
    styles = (("after the gross move", "tab:gray"), ("after 1 correction", "tab:blue"),
              ("after 2 corrections", "tab:orange"))
    with warnings.catch_warnings():  # a seed whose end effector left the cameras' view gives NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        for j, (label, colour) in enumerate(styles):
            e = curve.errors[:, :, j]
            q1, med, q3 = np.nanpercentile(e, [25, 50, 75], axis=1)
            ax.fill_between(step, q1, q3, color=colour, alpha=0.25, linewidth=0)
            for bound in (np.nanmin(e, axis=1), np.nanmax(e, axis=1)):
                ax.plot(step, bound, color=colour, lw=0.5, alpha=0.7)
            ax.plot(step, med, color=colour, lw=1.6, label=f"{label}: median, quartiles, min and max")
    if curve.extend_at is not None:
        ax.axvline(curve.extend_at, color="k", lw=0.8, ls="--")
        ax.annotate(f"last segment lengthened\nafter {curve.extend_at} steps", (curve.extend_at, 0),
                    xycoords=("data", "axes fraction"), xytext=(4, 4), textcoords="offset points", fontsize=8)
    for i, (s, value, label) in enumerate(BOOK_VALUES):
        if s > step[-1]:
            continue
        ax.axhline(value, color="tab:red", lw=0.7, ls=":")
        ax.plot([s], [value], marker="*", ms=11, color="tab:red", ls="none",
                label="the book's values (Fig. 11.7)" if i == 0 else None)
        ax.annotate(label.replace("book: ", "book "), (s, value), xytext=(6, 4), textcoords="offset points",
                    fontsize=8, color="tab:red")
    ax.set_yscale("log")
    ax.set_xlim(0, step[-1])
    ax.set_xlabel("learning steps")
    ax.set_ylabel("mean positioning error (length units)")
    right = ax.secondary_yaxis("right", functions=(lambda x: 100 * x / workspace_length,
                                                   lambda p: p * workspace_length / 100))
    right.set_ylabel(f"% of the work space ({workspace_length:.4g})")
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(loc="lower left", fontsize=8)
    ax.set_title(title or f"Positioning error, {len(curve.seeds)} seed(s), {curve.errors.shape[0]} evaluations")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _grid(plt, states: Sequence[FigureState], suptitle: str):
    box = np.concatenate([s.box.reshape(-1, 4) for s in states[:1]])
    lo, hi = box.min(axis=0), box.max(axis=0)
    pad = 0.12 * (hi - lo)
    lo, hi = lo - pad, hi + pad
    # Camera 1's image is wide and flat, camera 2's squarer: give camera 1 more width, then make
    # each row as tall as the taller of the two pictures.
    figure_width, ratios = 13.0, (1.5, 1.0)
    widths = [figure_width * r / sum(ratios) for r in ratios]
    row_height = max(widths[c] * (hi[2 * c + 1] - lo[2 * c + 1]) / (hi[2 * c] - lo[2 * c]) for c in (0, 1))
    fig, axes = plt.subplots(len(states), 2, figsize=(figure_width, 0.6 + len(states) * (row_height + 0.6)),
                             squeeze=False, layout="constrained", gridspec_kw={"width_ratios": list(ratios)})
    for row, state in zip(axes, states):
        for c, ax in enumerate(row):
            ax.set_xlim(lo[2 * c], hi[2 * c])
            ax.set_ylim(lo[2 * c + 1], hi[2 * c + 1])
            ax.set_aspect("equal")
            ax.tick_params(labelsize=7)
            ax.set_title(f"{CAMERAS[c]} — after {state.t} learning steps", fontsize=9)
    fig.suptitle(suptitle, fontsize=11)
    return fig, axes


def _camera(a: np.ndarray, c: int) -> np.ndarray:
    return a[..., 2 * c:2 * c + 2]


def _box(ax, LineCollection, state: FigureState, c: int):
    ax.add_collection(LineCollection(_camera(state.box, c), colors="0.55", linewidths=0.9, linestyles="--",
                                     zorder=1))


def plot_lattice(states: Sequence[FigureState], path: str | os.PathLike) -> None:
    """Fig. 11.4: the lattice (nodes w_r and lattice edges) in both camera image planes."""
    plt, LineCollection = _pyplot()
    fig, axes = _grid(plt, states, "Fig. 11.4 — the lattice in the camera image planes "
                                   "(dots: nodes w_r, lines: lattice neighbours, dashed: work-space box)")
    for row, state in zip(axes, states):
        for c, ax in enumerate(row):
            _box(ax, LineCollection, state, c)
            w = _camera(state.w, c)
            ax.add_collection(LineCollection(w[state.edges], colors="tab:blue", linewidths=0.5, zorder=2))
            ax.plot(w[:, 0], w[:, 1], ".", ms=2.5, color="k", zorder=3)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_residuals(states: Sequence[FigureState], path: str | os.PathLike) -> None:
    """Fig. 11.5: a cross where the cameras see the end effector at θ_r, a line from it to w_r."""
    plt, LineCollection = _pyplot()
    fig, axes = _grid(plt, states, "Fig. 11.5 — end effector at θ_r (crosses) and its residual to w_r (lines)")
    for row, state in zip(axes, states):
        for c, ax in enumerate(row):
            _box(ax, LineCollection, state, c)
            seen, w = _camera(state.seen, c), _camera(state.w, c)
            ax.add_collection(LineCollection(np.stack([seen, w], axis=1), colors="tab:red", linewidths=0.7,
                                             zorder=2))
            ax.plot(seen[:, 0], seen[:, 1], "x", ms=3.5, mew=0.8, color="k", zorder=3)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_tripods(states: Sequence[FigureState], path: str | os.PathLike) -> None:
    """Fig. 11.6: test moves along the box's three edges commanded through A_r, as the cameras see them."""
    plt, LineCollection = _pyplot()
    delta = states[0].delta
    fig, axes = _grid(plt, states, f"Fig. 11.6 — Jacobian test: moves of {delta:g} along x (red), y (green), "
                                   "z (blue) commanded through A_r; grey: where they should go")
    for row, state in zip(axes, states):
        for c, ax in enumerate(row):
            _box(ax, LineCollection, state, c)
            seen = _camera(state.seen, c)
            ideal = _camera(state.targets, c)
            got = _camera(state.tripods, c)
            for e in range(3):
                ax.add_collection(LineCollection(np.stack([seen, ideal[:, e]], axis=1), colors="0.8",
                                                 linewidths=1.6, zorder=2))
            for e in range(3):
                ax.add_collection(LineCollection(np.stack([seen, got[:, e]], axis=1), colors=AXIS_COLOURS[e],
                                                 linewidths=0.8, zorder=3))
    fig.savefig(path, dpi=110)
    plt.close(fig)


FIGURES = {"fig11_4.png": plot_lattice, "fig11_5.png": plot_residuals, "fig11_6.png": plot_tripods}


def plot_figures(states: Sequence[FigureState], out_dir: str | os.PathLike) -> list[str]:
    """Write fig11_4.png, fig11_5.png and fig11_6.png into `out_dir`; return their paths."""
    paths = []
    for name, draw in FIGURES.items():
        path = os.path.join(out_dir, name)
        draw(states, path)
        paths.append(path)
    return paths
