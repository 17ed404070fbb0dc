"""Experiments: training runs with a protocol, and what they measure and draw.

Holds `protocol` (the one training driver: a plan of steps, evaluations and changes of the world,
used by every command and the app), `curves` (the learning curve of Fig. 11.7 and the states the
book's figures show), `variants` (several variants side by side through a change), `paths` (the
diagonal path test of Fig. 11.10), `plots` (the pictures; matplotlib imported where it is used),
`gallery` (how the gallery's arms learn), `cameras` (the rendered cameras' centroid bias),
`camera_view` (a camera's live picture for the app), `bench`, `bench_joints` (`vmc bench`), and
`sweep` with `sweep_spec`, `sweep_runs`, `sweep_store`, `sweep_engines`, `sweep_report` (`vmc
sweep`: many runs over a SPEC's points and seeds, in local processes or on a Ray cluster, one
Parquet table).

May import: every other layer (vmc.core, vmc.world, vmc.beyond, vmc.model, vmc.io).
"""

from .curves import Curve, run_curve
from .protocol import Driver, Event, Plan

__all__ = ["Curve", "Driver", "Event", "Plan", "run_curve"]
