"""Bring your own URDF: a serial arm of your own, its scene derived from its reach, learnt as the book's.

What it shows:
- a URDF written here (a 3-joint arm with longer segments than the book's), loaded with yourdfpy
  through `Config(arm=PATH, ee_link=NAME)`: any serial chain of revolute or prismatic joints works;
- `vmc.io.config_file.with_auto_scene`: the book's box and cameras scaled to the arm's reach, and
  `check_config`, which refuses a scene the arm cannot reach or the cameras cannot see (one line);
- the learning curve of that arm (errors in its own length units: the box is bigger).

    python examples/own_urdf.py --steps 6000 --out my_arm

The command-line equivalent: `vmc curve --urdf my_arm.urdf --ee-link tip --auto-scene --out DIR`.
"""

from __future__ import annotations

import argparse
import os

from vmc import Config
from vmc.io.config_file import check_config, with_auto_scene
from vmc.experiments.curves import run_curve

URDF = """<?xml version="1.0"?>
<robot name="long_arm">
  <link name="base"/>
  <joint name="turn" type="revolute">
    <parent link="base"/><child link="column"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1416" upper="3.1416" effort="1" velocity="1"/>
  </joint>
  <link name="column"/>
  <joint name="shoulder" type="revolute">
    <parent link="column"/><child link="upper"/><origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="1" velocity="1"/>
  </joint>
  <link name="upper"/>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="fore"/><origin xyz="0 0 0.45"/><axis xyz="0 1 0"/>
    <limit lower="0.1" upper="2.8" effort="1" velocity="1"/>
  </joint>
  <link name="fore"/>
  <joint name="wrist" type="fixed">
    <parent link="fore"/><child link="tip"/><origin xyz="0 0 0.5"/>
  </joint>
  <link name="tip"/>
</robot>
"""


def main(steps: int = 6000, out: str = "my_arm", seeds: int = 2, lattice: tuple[int, int, int] = (7, 12, 4),
         eval_targets: int = 1000, quiet: bool = False):
    """Write the URDF to `out`/long_arm.urdf, derive its scene, learn for `steps` steps.

    Returns (config, curve): the configuration with the derived scene and the learning curve.
    """
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, "long_arm.urdf")
    with open(path, "w") as f:
        f.write(URDF)
    config = with_auto_scene(Config(arm=path, ee_link="tip", seeds=tuple(range(seeds)), lattice_shape=lattice))
    check_config(config, "long_arm")  # ConfigError (one line) if the arm cannot reach the box
    curve = run_curve(config, steps=steps, extend_at=None, eval_every=max(1, steps // 10),
                      eval_targets=eval_targets)
    if not quiet:
        ws = config.workspace
        print(f"work space {ws.low} .. {ws.high} (length {ws.length:.3g}); cameras at "
              f"{[tuple(round(x, 3) for x in c.position) for c in config.cameras.cameras]}")
        print(curve.summary())
    return config, curve


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=6000)
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--out", default="my_arm")
    args = parser.parse_args()
    main(args.steps, args.out, args.seeds)
