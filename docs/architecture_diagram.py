"""Draw docs/architecture.png: the layers of src/vmc, bottom to top, and the app beside them.

    python docs/architecture_diagram.py          # writes docs/architecture.png next to this file

Only matplotlib is needed. The boxes list the modules of each layer; a module marked * imports
its heavy dependency only where it is used (numba, matplotlib, trimesh/yourdfpy). Keep the lists
in step with src/vmc (docs/architecture.md has the same picture as text).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch  # noqa: E402

# Bottom to top: (name, what it is, its modules). The same order as tests/test_architecture.py's LAYERS.
LAYERS = [
    ("vmc.core", "errors and checks, limits, threads, schedules: imports nothing of vmc",
     "checks · limits · threads · schedules"),
    ("vmc.world", "ground truth: the arm, the cameras, the work space (the learner only calls look and move)",
     "urdf · robot · meshes* · saved_arm · gallery · cameras · sensors · workspace · world · scene"),
    ("vmc.beyond", "beyond the book: parts the learner composes; none of them knows the learner",
     "relearn · rapid · self_model · neural_gas"),
    ("vmc.model", "the book's model: one Config, the lattice of local linear maps, the 8-step rule",
     "config · lattice · initial · learner · guards · kernel* · redundant · evaluation · reference"),
    ("vmc.io", "configuration files and saved maps, each refused in one line when bad",
     "config_file · maps"),
    ("vmc.experiments", "training runs with a protocol, and what they measure and draw",
     "protocol · curves · variants · paths · plots* · gallery · bench · bench_joints"),
    ("vmc  (the face)  and  vmc.cli", "vmc/__init__.py re-exports the public names; cli.py is the vmc command",
     "__init__ · cli"),
]
COLOURS = ["#e8e8e8", "#d9ead3", "#fce5cd", "#cfe2f3", "#ead1dc", "#fff2cc", "#d0e0e3"]

BOX_W, BOX_H, GAP = 8.9, 0.82, 0.22
X0, Y0 = 1.3, 0.9


def layer_box(ax, y, name, what, modules, colour):
    ax.add_patch(FancyBboxPatch((X0, y), BOX_W, BOX_H, boxstyle="round,pad=0.02,rounding_size=0.08",
                                facecolor=colour, edgecolor="#444444", linewidth=1.0))
    ax.text(X0 + 0.15, y + BOX_H - 0.2, name, fontsize=11.5, fontweight="bold", va="center",
            family="DejaVu Sans Mono")
    ax.text(X0 + 0.15, y + BOX_H - 0.45, what, fontsize=8.2, va="center", color="#222222")
    ax.text(X0 + 0.15, y + 0.15, modules, fontsize=7.8, va="center", color="#333333",
            family="DejaVu Sans Mono")


def main(out: Path | None = None) -> Path:
    out = out or Path(__file__).resolve().with_name("architecture.png")
    top = Y0 + len(LAYERS) * (BOX_H + GAP)
    fig, ax = plt.subplots(figsize=(15.1, 8.4))
    ax.set_xlim(0, 16.2)
    ax.set_ylim(0, top + 0.9)
    ax.axis("off")

    ys = []
    for i, ((name, what, modules), colour) in enumerate(zip(LAYERS, COLOURS)):
        y = Y0 + i * (BOX_H + GAP)
        ys.append(y)
        layer_box(ax, y, name, what, modules, colour)

    ax.text(X0 + BOX_W / 2, top + 0.45, "the library  vmc  (src/vmc), in layers", fontsize=13,
            fontweight="bold", ha="center")
    ax.text(X0 + BOX_W / 2, Y0 - 0.45,
            "* a module with a heavy dependency (kernel: numba; plots: matplotlib; meshes: trimesh, yourdfpy),\n"
            "imported only where it is used: no face (__init__.py) imports it, so import vmc and vmc --help stay light",
            fontsize=7.8, ha="center", va="center", color="#444444")

    # "Imports only go down": one long arrow beside the stack.
    ax.add_patch(FancyArrowPatch((0.75, ys[-1] + BOX_H), (0.75, ys[0]), arrowstyle="-|>,head_width=6,head_length=10",
                                 mutation_scale=1.6, linewidth=2.2, color="#555555"))
    ax.text(0.45, (ys[0] + ys[-1] + BOX_H) / 2,
            "a module imports its own layer and those below it, never one above\n"
            "(checked for every module by tests/test_architecture.py)",
            rotation=90, fontsize=8.5, ha="center", va="center", color="#333333")

    # The app: a separate package on top, beside the library, importing it.
    ax_x, ax_w = X0 + BOX_W + 1.0, 4.9
    app_y, app_h = ys[4], ys[-1] + BOX_H - ys[4]
    ax.add_patch(FancyBboxPatch((ax_x, app_y), ax_w, app_h, boxstyle="round,pad=0.02,rounding_size=0.08",
                                facecolor="#f4cccc", edgecolor="#444444", linewidth=1.0))
    ax.text(ax_x + 0.15, app_y + app_h - 0.22, "app", fontsize=11.5, fontweight="bold", va="center",
            family="DejaVu Sans Mono")
    ax.text(ax_x + 0.15, app_y + app_h - 0.5, "a package of its own beside the library (app/):\nthe live web visualiser (viser), python -m app;\na view of a learner. vmc never imports app or viser",
            fontsize=8.2, va="top")
    ax.text(ax_x + 0.15, app_y + app_h - 1.28,
            "server        wiring, the push loop\n"
            "scene         the 3-D scene\n"
            "error_plot    the live error plot\n"
            "guard         every client message checked\n"
            "outgoing      every number sent finite\n"
            "learner_link  the line to the learner\n"
            "              + the panel (GUI) and the\n"
            "                session (learner, lock, commands)",
            fontsize=7.4, va="top", family="DejaVu Sans Mono", color="#333333")
    # The learner process.
    lp_y = app_y - 0.05 - (BOX_H + GAP) * 1.55
    ax.add_patch(FancyBboxPatch((ax_x, lp_y), ax_w, BOX_H * 1.25, boxstyle="round,pad=0.02,rounding_size=0.08",
                                facecolor="#ffffff", edgecolor="#aa4444", linewidth=1.0, linestyle="--"))
    ax.text(ax_x + 0.15, lp_y + BOX_H * 1.25 - 0.22, "app.trainer: the learner's own process", fontsize=8.6,
            fontweight="bold", va="center")
    ax.text(ax_x + 0.15, lp_y + 0.36, "trains at full speed (a vmc Learner);\n"
            "the app keeps a mirror, ~20 states a second", fontsize=7.8, va="center", color="#333333")
    ax.add_patch(FancyArrowPatch((ax_x + ax_w / 2, app_y), (ax_x + ax_w / 2, lp_y + BOX_H * 1.25),
                                 arrowstyle="<|-|>,head_width=4,head_length=7", mutation_scale=1.4,
                                 linewidth=1.3, color="#aa4444"))
    ax.text(ax_x + ax_w / 2 + 0.3, (app_y + lp_y + BOX_H * 1.25) / 2, "one socket\n(learner_link)",
            fontsize=7.4, va="center", color="#aa4444")

    # app -> vmc: it imports the library; the library never imports the app or viser.
    ax.add_patch(FancyArrowPatch((ax_x, app_y + app_h * 0.55), (X0 + BOX_W + 0.04, app_y + app_h * 0.55),
                                 arrowstyle="-|>,head_width=5,head_length=9", mutation_scale=1.5,
                                 linewidth=2.0, color="#555555"))
    ax.text((ax_x + X0 + BOX_W) / 2, app_y + app_h * 0.55 + 0.12, "imports\nvmc", fontsize=8.0, ha="center",
            va="bottom")

    fig.savefig(out, dpi=110, bbox_inches="tight", facecolor="white")
    plt.close(fig)
    return out


if __name__ == "__main__":
    print(main())
