"""The live visualiser, driven in-process through its GUI handles (a real viser server on a free port).

Setting `handle.value` fires a handle's callbacks synchronously in viser 1.1.1, and for a button
that is a click (buttons always fire, even with an unchanged value).
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from app import App
from app.__main__ import parse_args
from app.scene import box_edges
from app.session import Session
from vmc import Config, Learner
from helpers import click, wait_until


def wait_for(condition, timeout: float = 5.0) -> bool:
    return wait_until(condition, timeout, poll=0.01)


@pytest.fixture(scope="module")
def app():
    app = App(port=0, environment_map=False, speed=None)  # these tests train at full speed
    yield app
    app.close()


@pytest.fixture(autouse=True)
def paused(app):
    app.session.pause()
    app.panel.reach.reach_toggle.value = False
    yield
    app.session.pause()


def test_server_listens_on_a_free_port(app):
    assert app.port > 0 and app.server.get_port() == app.port
    assert app.pushes >= 1


def test_step_advances_by_one(app):
    t = app.session.learner.t
    click(app.panel.learn.step_button)
    assert app.session.learner.t == t + 1
    app.push()
    assert f"step {t + 1}" in app.panel.top.status.content


def test_run_and_pause(app):
    click(app.panel.learn.run_button)
    t = app.session.learner.t
    assert wait_for(lambda: app.session.learner.t > t + 50, timeout=30)  # the learner process starts first
    click(app.panel.learn.pause_button)
    time.sleep(0.05)
    t = app.session.learner.t
    time.sleep(0.2)
    assert app.session.learner.t == t and not app.session.running


def test_speed_limit_is_obeyed(app):
    app.panel.learn.speed.value = 2.0  # 100 steps/s
    try:
        click(app.panel.learn.run_button)
        time.sleep(0.1)
        t = app.session.learner.t
        time.sleep(1.0)
        done = app.session.learner.t - t
        click(app.panel.learn.pause_button)
        assert 40 <= done <= 160
    finally:
        app.panel.learn.speed.value = 4.0


def test_reset_gives_a_fresh_network(app):
    app.session.step(30)
    click(app.panel.learn.reset_button)
    lrn = app.session.learner
    fresh = Learner(Config(arm="arm3", seeds=(0,)))
    assert lrn.t == 0 and not lrn.extended
    np.testing.assert_array_equal(lrn.w, fresh.w)
    np.testing.assert_array_equal(lrn.A, fresh.A)


def test_robot_and_seed_choice(app):
    try:
        app.panel.learn.robot.value = "arm5"
        assert app.session.learner.L == 5
        app.push()
        assert app.scene.urdf_model is app.session.learner.world.arm.urdf
        assert len(app.scene.urdf.get_actuated_joint_names()) == 5
        app.panel.learn.seed.value = 3
        assert app.session.seed == 3 and app.session.learner.config.seeds == (3,)
    finally:
        app.panel.learn.robot.value = "arm3"
        app.panel.learn.seed.value = 0
    assert app.session.learner.L == 3


def test_extend_and_restore_change_the_arm_and_the_urdf(app):
    base = app.session.learner.world.arm
    click(app.panel.learn.extend_button)
    arm = app.session.learner.world.arm
    assert app.session.learner.extended and arm is not base
    assert arm.last_segment_length == pytest.approx(base.last_segment_length + 0.05)
    app.push()
    assert app.scene.urdf_model is arm.urdf
    assert "last segment extended" in app.panel.top.status.content
    assert app.session.snapshot().marks[-1][1] == "extend"
    click(app.panel.learn.restore_button)
    assert app.session.learner.world.arm is base
    app.push()
    assert app.scene.urdf_model is base.urdf


def test_slider_changes_reach_the_learner(app):
    panel = app.panel
    panel.schedules.schedule_inputs["eps_initial"].value = 0.5
    panel.schedules.schedule_inputs["sigma_out_final"].value = 0.2
    panel.schedules.t_max.value = 5000
    sch = app.session.learner.config.schedules
    assert sch.eps.initial == 0.5 and sch.sigma_out.final == pytest.approx(0.2)
    assert sch.eps.t_max == 5000 and sch.sigma.t_max == 5000
    app.push()
    assert "ε = 0.5" in panel.schedules.schedule_values.content  # at t = 0 the value is the initial one
    # An impossible combination is refused with one line and changes nothing.
    panel.schedules.schedule_inputs["sigma_out_initial"].value = 0.0
    assert "sigma_out" in panel.error and app.session.learner.config.schedules.sigma_out.initial == 2.0
    app.push()
    assert "⚠" in panel.top.status.content
    for key, value in (("eps_initial", 1.0), ("sigma_out_final", 0.05), ("sigma_out_initial", 2.0)):
        panel.schedules.schedule_inputs[key].value = value
    panel.schedules.t_max.value = 10_000


def test_reaching_uses_the_map_without_learning(app):
    app.session.step(200)
    t = app.session.learner.t
    target = (0.3, 0.1, 0.1)
    reach = app.panel.reach.reach_to(target)
    expected = app.session.learner.reach(target, corrections=1)
    assert app.session.learner.t == t  # dragging tests the map, it does not train it
    np.testing.assert_allclose(reach.thetas, expected["thetas"])
    assert reach.winner == expected["winner"] and reach.inside_workspace
    assert app.panel.reach.reach_toggle.value
    app.push()
    assert f"Winner node **{expected['winner']}**" in app.panel.reach.reach_text.content
    snap = app.session.snapshot()
    np.testing.assert_allclose(snap.pose, expected["thetas"][-1])  # the arm is drawn reaching
    outside = app.panel.reach.reach_to((0.3, 0.1, 0.28))  # above the box, within a tenth of it
    assert outside is not None and not outside.inside_workspace
    app.push()
    assert "outside the work space" in app.panel.reach.reach_text.content
    # Beyond a tenth of the box a target is refused: nothing changes, the inputs show the one in force.
    app.panel.reach.target_input.value = (1.5, 0.0, 0.12)  # as a page sends a typed value
    assert "within the work space grown by a tenth" in app.panel.error
    np.testing.assert_allclose(app.session.snapshot().reach_target, (0.3, 0.1, 0.28))
    np.testing.assert_allclose(app.panel.reach.target_input.value, (0.3, 0.1, 0.28))
    np.testing.assert_allclose(app.panel.reach.drag.position, (0.3, 0.1, 0.28))


def test_trace_the_diagonal_plays_the_learned_path(app):
    from vmc.experiments.paths import trace_diagonal

    app.session.step(300)
    t = app.session.learner.t
    click(app.panel.reach.trace_button)
    expected = trace_diagonal(app.session.learner, n=50)
    assert app.session.learner.t == t  # tracing tests the map, it does not train it
    snap = app.session.snapshot()
    np.testing.assert_allclose(snap.path, expected.positions)
    np.testing.assert_allclose(snap.path_targets[[0, -1]], [app.session.learner.config.workspace.low,
                                                            app.session.learner.config.workspace.high])
    assert any(np.allclose(snap.pose, th) for th in expected.thetas)  # the arm is drawn on the path
    assert "largest joint-angle jump" in snap.message
    app.push()
    assert app.scene.path.visible and len(app.scene.path.points) == 49
    app.session.reset()
    assert app.session.snapshot().path is None


def test_learn_while_reaching_trains_at_the_target(app):
    app.panel.reach.learn_toggle.value = True
    try:
        t = app.session.learner.t
        app.panel.reach.reach_to((0.25, -0.1, 0.1))
        assert app.session.learner.t == t + 1
        assert app.session.learner.config.workspace.low == (0.1, -0.35, 0.0)  # put back
        np.testing.assert_allclose(app.session.learner.last.target[0], (0.25, -0.1, 0.1), atol=1e-8)
    finally:
        app.panel.reach.learn_toggle.value = False


def test_views_draw_the_lattice_in_both_cameras(app):
    app.panel.cameras.show_crosses.value = True
    app.panel.cameras.show_tripods.value = True
    try:
        app.session.step(5)
        app.push()
        snap = app.session.snapshot()
        lattice = app.scene.views.drawings(snap)
        full = app.scene.views.drawings(snap, crosses=True, tripods=True)
        for plain, rich in zip(lattice, full):
            assert len(plain.segments) > 500 and len(plain.dots) > 300
            assert len(rich.segments) > len(plain.segments)
        for handle in app.panel.cameras.pictures:
            assert handle.image.ndim == 3 and handle.image.dtype == np.uint8
    finally:
        app.panel.cameras.show_crosses.value = False
        app.panel.cameras.show_tripods.value = False


def test_shadows_checkbox_switches_the_scene_lights(app, monkeypatch):
    sent = []
    monkeypatch.setattr(app.server.scene, "configure_default_lights",
                        lambda enabled=True, cast_shadow=True: sent.append((enabled, cast_shadow)))
    assert app.panel.cameras.shadows.value is True  # App's default: shadows on
    try:
        app.panel.cameras.shadows.value = False
        app.panel.cameras.shadows.value = True
        assert sent == [(True, False), (True, True)]  # the lights stay on; only their shadows go
    finally:
        app.panel.cameras.shadows.value = True


def test_workspace_wireframe_has_twelve_edges():
    edges = box_edges((0.1, -0.35, 0.0), (0.5, 0.35, 0.23))
    assert edges.shape == (12, 2, 3)
    lengths = np.sort(np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1))
    np.testing.assert_allclose(lengths, [0.23] * 4 + [0.4] * 4 + [0.7] * 4)


def test_reproduce_the_book_extends_at_7000_and_stops_at_10000(app):
    click(app.panel.learn.book_button)
    assert wait_for(lambda: not app.session.running, timeout=120)  # 10 000 steps: slow on a loaded machine
    snap = app.session.snapshot()
    assert snap.t == 10_000 and snap.extended
    assert (7000, "extend") in snap.marks
    assert "book run done" in snap.message
    steps = snap.history[0]
    assert steps[0] == 0 and steps[-1] == 10_000 and len(steps) >= 100
    click(app.panel.learn.reset_button)


def test_many_tabs_pressing_buttons_at_once(app):
    panel = app.panel
    buttons = [panel.learn.step_button, panel.learn.run_button, panel.learn.pause_button, panel.learn.extend_button, panel.learn.restore_button]
    errors = []

    def press(seed):
        rng = np.random.default_rng(seed)
        try:
            for _ in range(40):
                click(buttons[rng.integers(len(buttons))])
                if rng.random() < 0.2:
                    app.push()
        except Exception as exc:  # pragma: no cover - the assertion below reports it
            errors.append(exc)

    threads = [threading.Thread(target=press, args=(i,)) for i in range(6)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    app.session.pause()
    assert not errors
    lrn = app.session.learner
    assert lrn.w.shape == (1, 336, 4) and np.all(np.isfinite(lrn.w))
    assert app.session.snapshot().t == lrn.t
    click(panel.learn.restore_button)


def test_command_line():
    args = parse_args([])
    assert (args.host, args.port, args.robot, args.seed, args.run) == ("127.0.0.1", 8080, None, 0, False)
    assert (args.maps, args.view_only, args.urdf, args.config, args.auto_scene) == ("maps", False, None, None, False)
    assert args.shadows is True and parse_args(["--no-shadows"]).shadows is False
    args = parse_args(["--host", "0.0.0.0", "--port", "0", "--robot", "arm5", "--seed", "4", "--run"])
    assert (args.host, args.port, args.robot, args.seed, args.run) == ("0.0.0.0", 0, "arm5", 4, True)
    with pytest.raises(SystemExit):
        parse_args(["--robot", "arm7"])
    with pytest.raises(SystemExit):
        parse_args(["--seed", "-1"])


def test_session_refuses_bad_input_in_one_line():
    s = Session()
    try:
        with pytest.raises(ValueError, match="unknown robot 'arm9'"):
            s.reset(robot="arm9")
        with pytest.raises(ValueError, match="speed must be > 0"):
            s.set_speed(0)
        with pytest.raises(ValueError, match="unknown schedule values"):
            s.set_schedules(eps_middle=0.3)
        assert s.learner.t == 0 and s.robot == "arm3"
    finally:
        s.close()
