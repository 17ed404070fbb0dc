"""Camera shifts: the learner really sees through the moved camera; the variant runner and CLI."""

import csv
import os

import numpy as np
import pytest

from vmc import Config, Learner, positioning_error
from vmc.cli import main
from vmc.experiments.curves import ExperimentError
from vmc.experiments.variants import Change, parse_shift, parse_variant, recovery, run_variant

SMALL = Config(lattice_shape=(3, 4, 2), seeds=(0, 1))


def test_shift_moves_and_turns_the_camera_model():
    learner = Learner(SMALL)
    world = learner.world
    before = world.cameras.cameras[1]
    world.shift_camera(1, 0.02, -0.01, 0.03, yaw_deg=2.0, pitch_deg=0.0)
    after = world.cameras.cameras[1]
    assert np.allclose(np.subtract(after.position, before.position), [0.02, -0.01, 0.03])
    fwd0, fwd1 = before.rotation[2], after.rotation[2]
    # yaw turns the optical axis about world z by 2 degrees (its horizontal part)
    h0, h1 = fwd0[:2] / np.linalg.norm(fwd0[:2]), fwd1[:2] / np.linalg.norm(fwd1[:2])
    assert np.degrees(np.arccos(np.clip(h0 @ h1, -1, 1))) == pytest.approx(2.0, abs=1e-6)
    assert world.cameras.cameras[0] == before.__class__(**{f: getattr(Learner(SMALL).world.cameras.cameras[0], f)
                                                           for f in ("position", "look_at", "focal_length", "up")})
    assert world.cameras_moved
    world.restore_cameras()
    assert not world.cameras_moved and world.cameras.cameras[1] == before


def test_the_learner_sees_targets_and_the_arm_through_the_moved_camera():
    learner = Learner(SMALL)
    world = learner.world
    x = np.array([[0.3, 0.1, 0.1]])
    theta = np.array([[0.2, 0.5, 1.3]])
    u0, v0 = world.look(x), world.move(theta)
    Change("shift", 1, camera=2, shift=(0.0, 0.0, 0.0, 1.0, 0.0)).apply(learner)
    u1, v1 = world.look(x), world.move(theta)
    assert np.array_equal(u0[:, :2], u1[:, :2])  # camera 1 untouched
    # a 1° yaw slides camera 2's image sideways by about f tan 1° = 8.7e-4 (x here is near its axis)
    assert abs(u1[0, 2] - u0[0, 2]) == pytest.approx(0.05 * np.tan(np.radians(1.0)), rel=0.05)
    assert np.allclose(u1, world.cameras.see(x)) and np.allclose(v1, world.cameras.see(world.arm.forward(theta)))
    # the learning step uses the same view: its image of the target is the moved camera's
    learner.step(1)
    assert np.allclose(learner.last.u, world.cameras.see(learner.last.target))


def test_a_shift_raises_the_error_of_a_trained_net():
    learner = Learner(Config(seeds=(0, 1)))
    learner.step(2500)
    before = positioning_error(learner, 300)[:, 1]
    learner.world.shift_camera(1, *parse_shift("0.02,0,0.01,1,0.5"))
    after = positioning_error(learner, 300)[:, 1]
    assert np.all(after > 1.5 * before)


def test_run_variant_measures_before_after_and_densely_after_the_change():
    result = run_variant(SMALL, steps=300, change=Change("shift", 200, shift=(0.01, 0, 0, 0, 0)), eval_every=100,
                         dense_every=25, dense_span=50, eval_targets=30)
    c = result.curve
    assert c.step.tolist() == [0, 100, 200, 200, 225, 250, 300]
    assert c.extended.tolist() == [False, False, False, True, True, True, True]
    rec = recovery(c, tolerance=1e9, window=50)
    assert np.all(rec.steps == 0) and rec.recovered() == 2
    with pytest.raises(ExperimentError):
        run_variant(SMALL, steps=100, change=Change("shift", 200))


def test_variant_tokens():
    base = Config()
    assert parse_variant("default", base)[1] == base
    book = parse_variant("book", base)[1]  # "book" is the literal text, as Config.book() is
    assert book == Config.book() and parse_variant("book", Config(arm="arm5"))[1] == Config.book(arm="arm5")
    gas = parse_variant("gas:50", base)[1]
    assert gas.input_map == "gas" and gas.n_nodes == 50
    lat = parse_variant("lattice:100+relearn+sensor:1024:centroid", base)[1]
    assert lat.lattice_shape == (5, 5, 4) and lat.relearn is not None and lat.sensors[0].mode == "centroid"
    for bad in ("lattice:77", "warp", "sensor:x"):
        with pytest.raises(ValueError):
            parse_variant(bad, base)
    with pytest.raises(ExperimentError):
        parse_shift("1,2,3")


def test_cli_curve_with_a_camera_shift(tmp_path, capsys):
    out = tmp_path / "shift"
    code = main(["curve", "--out", str(out), "--seeds", "2", "--steps", "300", "--eval-every", "100",
                 "--eval-targets", "30", "--lattice", "3x4x2", "--shift-at", "200", "--shift", "0.02,0,0,1,0",
                 "--no-plot", "--quiet"])
    assert code == 0
    rows = list(csv.DictReader(open(out / "curve.csv")))
    assert {(r["step"], r["extended"]) for r in rows} >= {("200", "0"), ("200", "1"), ("300", "1")}
    assert "camera" not in capsys.readouterr().err


def test_cli_compare_writes_one_csv_figure_and_table(tmp_path, capsys):
    out = tmp_path / "cmp"
    code = main(["compare", "default", "relearn", "gas", "--out", str(out), "--seeds", "2", "--steps", "300",
                 "--change", "shift", "--change-at", "200", "--eval-targets", "30", "--lattice", "3x4x2",
                 "--dense-span", "50", "--quiet"])
    assert code == 0
    assert {"compare.csv", "compare.md", "compare.png"} <= set(os.listdir(out))
    names = {r["variant"] for r in csv.DictReader(open(out / "compare.csv"))}
    assert names == {"default", "relearn", "gas"}
    assert "| relearn |" in capsys.readouterr().out
    assert main(["compare", "default", "--out", str(out), "--steps", "100", "--change-at", "200"]) == 2
