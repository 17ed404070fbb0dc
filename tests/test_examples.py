"""Every script in examples/ runs, with small step counts so that this stays quick."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SMALL = (3, 4, 2)


def example(name: str):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.__doc__ and callable(module.main)
    return module


def test_learn_curve(tmp_path):
    out = tmp_path / "curve.png"
    curve = example("learn_curve").main(steps=600, seeds=2, extend_at=500, eval_targets=200, out=str(out),
                                        lattice=SMALL, quiet=True)
    assert out.stat().st_size > 10_000
    assert curve.step.tolist() == [0, 100, 200, 300, 400, 500, 500, 600]
    # it learnt: a 24-node lattice early in the book's schedules learns slowly and unevenly (one
    # seed's error may rise for a while), so the mean of the two seeds (measured 0.61 of the start)
    assert curve.at(500, extended=False)[:, 1].mean() < 0.8 * curve.errors[0, :, 1].mean()


def test_reach_with_saved_map(tmp_path):
    results = example("reach_with_saved_map").main(steps=300, map_path=str(tmp_path / "m.npz"), lattice=SMALL,
                                                   quiet=True)
    assert len(results) == 3 and (tmp_path / "m.npz").exists()
    assert all(len(r["errors"]) == 3 and np.all(np.isfinite(r["errors"])) for r in results)


def test_own_urdf(tmp_path):
    config, curve = example("own_urdf").main(steps=300, out=str(tmp_path), seeds=1, lattice=SMALL, eval_targets=50,
                                             quiet=True)
    assert config.arm.endswith("long_arm.urdf") and config.workspace.length > 0.7  # a bigger arm, a bigger box
    assert curve.errors[-1, 0, 1] < curve.errors[0, 0, 1]


def test_compare_variants():
    # The full lattice: a tiny one learns too little in a few hundred steps for the extension to show.
    rows = example("compare_variants").main(steps=600, change_at=400, seeds=2, eval_targets=200, quiet=True)
    assert set(rows) == {"default", "book", "relearn"}
    assert rows["default"][0] < 0.1 and rows["default"][0] < rows["book"][0]  # vmc's rule learns; the literal one less
    assert all(rows[name][1] > rows[name][0] for name in ("default", "relearn"))  # the extension is felt
