"""The gallery's arms (vmc.world.gallery) with vmc's rule and with rapid learning, side by side (issue 25).

    python benchmarks/rapid_gallery.py --out docs/curves/rapid-gallery [--seeds 2] [--steps 10000] [NAME ...]

For each arm, `vmc compare default rapid --robot NAME --change none` (the same protocol: its
automatic scene, an evaluation of 1000 fresh targets every 100 steps): one folder per arm under
--out with its compare.csv and compare.md, and one table (printed, and written to --out/gallery.md)
of the movements until the median error after one correction is first at or below 1 % and 0.3 %
of the work space's longest edge (every seed's in brackets), and the final errors in % of it.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from vmc.beyond.rapid import RapidConfig
from vmc.experiments.variants import Change, compare, movements_to
from vmc.io.config_file import gallery_config
from vmc.world import gallery
from vmc.world.robot import ArmModel


def _cell(curve, level: float) -> str:
    median, last = movements_to(curve, level)
    if np.isnan(median):
        return "—"
    return f"{median:.0f} ({'—' if np.isnan(last) else f'{last:.0f}'})"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("names", nargs="*", help="only these arms (default: every installed one)")
    p.add_argument("--out", required=True)
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--steps", type=int, default=10_000)
    a = p.parse_args(argv)
    command = "python benchmarks/rapid_gallery.py " + " ".join(argv if argv is not None else sys.argv[1:])
    lines = [f"`{command}`", "",
             "| arm | joints | vmc's rule: movements to 1 % (every seed) | to 0.3 % | rapid: to 1 % | to 0.3 % "
             "| final, vmc's rule / rapid (% of the work space) | seconds |",
             "|---|---|---|---|---|---|---|---|"]
    print("\n".join(lines), flush=True)
    entries = [gallery.robot(n) for n in a.names] if a.names else gallery.available()
    for entry in entries:
        started = time.perf_counter()
        base = gallery_config(entry.name, seeds=tuple(range(a.seeds)))
        out = os.path.join(a.out, entry.name)
        results = compare([("default", base), ("rapid", base.replace(rapid=RapidConfig()))], out, steps=a.steps,
                          change=Change("none"), plot=False,
                          command=f"vmc compare default rapid --robot {entry.name} --seeds {a.seeds} "
                                  f"--steps {a.steps} --change none --out {out}")
        default, rapid = (r.curve for r in results)
        final = [100 * float(np.median(c.errors[-1, :, 1])) / base.workspace.length for c in (default, rapid)]
        joints = ArmModel.from_urdf(entry.path, entry.ee_link).n_joints
        line = (f"| {entry.name} | {joints} | {_cell(default, 0.01)} | {_cell(default, 0.003)} | "
                f"{_cell(rapid, 0.01)} | {_cell(rapid, 0.003)} | {final[0]:.3f} / {final[1]:.3f} | "
                f"{time.perf_counter() - started:.0f} |")
        lines.append(line)
        print(line, flush=True)
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "gallery.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
