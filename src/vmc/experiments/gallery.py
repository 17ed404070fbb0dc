"""`vmc robots --measure`: how well each arm of the gallery (vmc.world.gallery) learns."""

from __future__ import annotations

import time

from ..io.config_file import gallery_config
from ..world import gallery
from ..world.robot import ArmModel
from .curves import run_curve


def measure(names=None, steps: int = 6000, seeds=(0, 1), out=print) -> list[dict]:
    """`vmc robots --measure`: each arm learns `steps` steps with `seeds` in its auto scene; the
    positioning error after two corrections (mean over seeds, % of the work space's longest edge)."""
    from ..experiments.curves import run_curve
    from .robot import ArmModel

    rows = []
    out("| robot | joints | end-effector link | error after %d steps (%d seeds, auto scene) | seconds |" % (steps, len(seeds)))
    out("|---|---|---|---|---|")
    for entry in [gallery.robot(n) for n in names] if names else gallery.available():
        started = time.perf_counter()
        config = gallery_config(entry.name, seeds=tuple(seeds))
        curve = run_curve(config, steps=steps, extend_at=None, eval_every=steps, eval_targets=1000)
        error = 100 * float(curve.errors[-1, :, 2].mean()) / config.workspace.length
        row = {"robot": entry.name, "joints": ArmModel.from_urdf(entry.path, entry.ee_link).n_joints,
               "ee_link": entry.ee_link, "error_percent": error, "seconds": time.perf_counter() - started}
        rows.append(row)
        out(f"| {row['robot']} | {row['joints']} | `{row['ee_link']}` | {error:.2f} % | {row['seconds']:.1f} |")
    return rows
