"""benchmarks/exact_map_floor.py: exact output maps at a learner's nodes (ground truth, for the
measurement of docs/model.md §8) put the end effector where each node's w_r is seen, and reach
better than the learned maps they replace."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

from vmc import Config, Learner, positioning_error

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "exact_map_floor.py"


def _module():
    spec = importlib.util.spec_from_file_location("exact_map_floor", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_exact_output_maps_see_w_and_reach_better_than_learned(capsys):
    floor = _module()
    for arm in ("arm3", "arm5"):
        learner = Learner(Config(arm=arm, seeds=(0, 1)))
        learner.step(1500)
        targets = np.stack([learner.config.workspace.sample(rng, 500) for rng in learner.eval_rngs])
        learned = positioning_error(learner, targets=targets)
        theta, A, kept = floor.exact_output_maps(learner)
        assert kept == 0
        # The end effector goes where w_r is seen, to within w_r's own distance from the images of
        # 3-D points (where it lies off them, the least-squares pose).
        seen = learner.world.move(theta)
        J = floor.image_jacobians(learner.world, theta)
        residual = learner.w - seen
        tangent = (J @ (np.linalg.pinv(J, rcond=floor._RCOND) @ residual[..., None]))[..., 0]
        assert np.abs(tangent).max() < 1e-9  # nothing left that a joint move could remove
        # (after 1500 steps the nodes lie within about 0.1 % of the image's extent of those images)
        assert np.median(np.linalg.norm(residual, axis=-1)) < 1e-2 * np.ptp(learner.w, axis=1).max()
        # A_r inverts the image Jacobian on the images' 3-D tangent space.
        np.testing.assert_allclose(J @ A @ J, J, atol=1e-9 * np.abs(J).max())
        learner.theta[:], learner.A[:] = theta, A
        exact = positioning_error(learner, targets=targets)
        assert np.all(exact < learned), (arm, learned, exact)
    assert floor.main(["--seeds", "1", "--steps", "300", "--targets", "100"]) == 0
    assert "| 2 corrections |" in capsys.readouterr().out
