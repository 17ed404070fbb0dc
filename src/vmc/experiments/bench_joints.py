"""`vmc bench --joints`: what a learning step and one World.move cost as the arm gets more joints.

The arms are plain revolute chains written on the fly (`serial_chain_urdf`): a turning base, then
joints alternating between pitch and roll, segments shrinking so that every chain reaches about as
far as the book's arm. Each learns in its own automatic scene. Timings are the best of a few
repeats of the CPU time this process used (less disturbed by other processes than the wall clock;
compare rows with each other, and re-measure on a quiet machine for absolute figures).
"""

from __future__ import annotations

import tempfile
import time
from typing import Callable
from pathlib import Path

import numpy as np

JOINT_COUNTS = (3, 4, 5, 6, 7, 8, 9, 10, 11, 12)


def serial_chain_urdf(n_joints: int, reach: float = 0.8) -> str:
    """URDF text of an n-joint revolute chain: base yaw, then pitch/roll alternating; tip link `end_effector`."""
    lines = ['<?xml version="1.0"?>', f'<robot name="chain{n_joints}">', '<link name="base"/>']
    seg = reach / max(n_joints - 1, 1)
    parent = "base"
    for j in range(n_joints):
        axis = "0 0 1" if j == 0 else ("0 1 0" if j % 2 == 1 or j == n_joints - 1 else "1 0 0")
        z = 0.13 if j == 0 else (0.0 if j == 1 else seg)
        lines += [f'<link name="l{j}"/>',
                  f'<joint name="j{j}" type="revolute"><parent link="{parent}"/><child link="l{j}"/>'
                  f'<origin xyz="0 0 {z:.6f}"/><axis xyz="{axis}"/>'
                  f'<limit lower="-2.6" upper="2.6" effort="1" velocity="1"/></joint>']
        parent = f"l{j}"
    lines += ['<link name="end_effector"/>',
              f'<joint name="tip" type="fixed"><parent link="{parent}"/><child link="end_effector"/>'
              f'<origin xyz="0 0 {seg:.6f}"/></joint>', '</robot>']
    return "\n".join(lines)


def measure_joints(quick: bool = False, counts=JOINT_COUNTS) -> list[dict]:
    """Per joint count: seconds per learning step (1 network) and per World.move of one pose."""
    from .bench import _best, _steps
    from ..model.config import Config
    from ..model.learner import Learner
    from ..world.scene import auto_scene
    from ..world.robot import ArmModel

    steps, repeats = (30, 1) if quick else (300, 3)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for n in counts:
            path = Path(folder) / f"chain{n}.urdf"
            path.write_text(serial_chain_urdf(n))
            workspace, cameras = auto_scene(ArmModel.from_urdf(path))
            learner = Learner(Config(arm=str(path), workspace=workspace, cameras=cameras, seeds=(0,)))
            theta = np.full((1, n), 0.3)
            step = _steps(learner, steps, repeats)  # every repeat from the same state, after a warm-up
            move = _best(lambda: [learner.world.move(theta) for _ in range(200)], repeats, time.process_time) / 200
            rows.append({"joints": n, "step": step, "move": move, "fused": learner.world.fused})
    return rows


def report_joints(rows: list[dict]) -> str:
    six = next((r for r in rows if r["joints"] == 6), rows[0])
    lines = ["cost by number of joints (revolute chains, 1 network, auto scene; best of repeats)",
             "  joints   µs/step   x 6 joints   µs/move   move by"]
    for r in rows:
        lines.append(f"  {r['joints']:6d}  {r['step'] * 1e6:8.0f}   {r['step'] / six['step']:10.2f}   "
                     f"{r['move'] * 1e6:7.1f}   {'fused map' if r['fused'] else 'chain'}")
    return "\n".join(lines)


def run_joints_bench(quick: bool = False, out: Callable[[str], None] = print) -> list[dict]:
    """`vmc bench --joints`: per-step cost over 3…12-joint chains."""
    rows = measure_joints(quick)
    out(report_joints(rows))
    return rows
