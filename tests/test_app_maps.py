"""The visualiser's saved maps, view-only mode, custom robots, GUI value checks and camera nudges,
driven in-process through the GUI handles (see tests/test_app.py: `handle.value = x` fires the
handle's callbacks synchronously; for a button that is a click).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

from app import App
from app.__main__ import custom_robot, main, parse_args
from app.server import startup_warning
from app.session import Session
from app.state import SENSOR_KINDS, Options
from vmc.io.maps import save_learner
from helpers import click

ROOT = Path(__file__).resolve().parents[1]
SLIDER_URDF = ROOT / "examples" / "slider.urdf"
SLIDER_TOML = ROOT / "examples" / "slider.toml"
TARGETS = np.array([[0.3, 0.1, 0.1], [0.2, -0.2, 0.05], [0.45, 0.3, 0.2]])


def load_through_the_panel(panel, sandbox: Path, learner, file: str) -> None:
    """Save `learner` as `file` in the app's maps folder and load it with the panel's Load button."""
    (sandbox / "maps").mkdir(exist_ok=True)
    save_learner(learner, sandbox / "maps" / file)
    panel.maps.map_name.value = file
    click(panel.maps.load_button)
    assert panel.error == ""


def files_under(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def slider_robot():
    if not SLIDER_URDF.is_file():
        pytest.skip("examples/slider.urdf is not there")
    return custom_robot(parse_args(["--urdf", str(SLIDER_URDF), "--ee-link", "tool", "--auto-scene"]))


@pytest.fixture(scope="module")
def sandbox(tmp_path_factory) -> Path:
    """A folder holding the maps folder (which does not exist yet) and an 'outside' next to it."""
    return tmp_path_factory.mktemp("sandbox")


@pytest.fixture(scope="module")
def app(sandbox):
    name, config = slider_robot()
    app = App(port=0, environment_map=False, robots={name: config}, maps_dir=str(sandbox / "maps"))
    yield app
    app.close()


@pytest.fixture(autouse=True)
def fresh(request):
    if "app" in request.fixturenames:
        app = request.getfixturevalue("app")
        app.session.pause()
        app.panel.reach.reach_toggle.value = False
        app.panel.error = ""
    yield


# --- saved maps ----------------------------------------------------------------------------------


def test_save_then_load_reaches_identically(app, sandbox):
    panel, session = app.panel, app.session
    maps = sandbox / "maps"
    assert not maps.exists()  # created when first needed
    click(panel.learn.reset_button)
    session.step(300)
    before = [session.learner.reach(x, corrections=1) for x in TARGETS]
    panel.maps.map_name.value = "trained"
    click(panel.maps.save_button)
    assert panel.error == "" and (maps / "trained.npz").is_file()
    assert "trained.npz" in panel.maps.map_list.options
    session.step(50)  # the saved network would have gone on like this
    w_next, A_next = session.learner.w.copy(), session.learner.A.copy()
    session.step(150)
    click(panel.learn.extend_button)  # a different state entirely, and an extended arm
    click(panel.maps.load_button)
    lrn = session.learner
    assert panel.error == "" and lrn.t == 300 and not lrn.extended
    app.push()
    assert "loaded map trained.npz" in panel.top.status.content  # the message line says so
    for x, expected in zip(TARGETS, before):
        got = lrn.reach(x, corrections=1)
        np.testing.assert_array_equal(got["thetas"], expected["thetas"])
        assert got["winner"] == expected["winner"]
    session.step(50)  # generators restored: learning goes on exactly as it would have
    np.testing.assert_array_equal(session.learner.w, w_next)
    np.testing.assert_array_equal(session.learner.A, A_next)
    app.push()
    assert "step 350" in panel.top.status.content


@pytest.mark.parametrize("name", ["../x", "../../x", "/tmp/x", "a/b", "..", ".hidden", "", "x\\y", "x\0y", " x"])
def test_bad_map_names_are_refused_and_write_nothing(app, sandbox, name):
    panel, session = app.panel, app.session
    (sandbox / "maps").mkdir(exist_ok=True)
    everything = files_under(sandbox)
    t, w = session.learner.t, session.learner.w.copy()
    panel.maps.map_name.value = name
    click(panel.maps.save_button)
    assert "map name" in panel.error and "\n" not in panel.error
    click(panel.maps.load_button)
    assert "map name" in panel.error
    assert files_under(sandbox) == everything and not Path("/tmp/x.npz").exists()
    assert session.learner.t == t and np.array_equal(session.learner.w, w)
    app.push()
    assert "⚠ map name" in panel.top.status.content


def test_a_link_out_of_the_maps_folder_is_refused(app, sandbox):
    maps = sandbox / "maps"
    maps.mkdir(exist_ok=True)
    outside = sandbox / "outside.npz"
    link = maps / "link.npz"
    if not link.exists():
        link.symlink_to(outside)
    app.panel.maps.map_name.value = "link"
    click(app.panel.maps.save_button)
    assert "outside the maps folder" in app.panel.error
    assert not outside.exists()


def test_missing_and_broken_maps_change_nothing(app, sandbox):
    panel, session = app.panel, app.session
    maps = sandbox / "maps"
    maps.mkdir(exist_ok=True)
    (maps / "broken.npz").write_bytes(b"PK\x03\x04 not really a zip")
    (maps / "empty.npz").write_bytes(b"")
    learner = session.learner
    for name, problem in (("nothing-here", "not found"), ("broken", "corrupted"), ("empty", "empty")):
        panel.maps.map_name.value = name
        click(panel.maps.load_button)
        assert problem in panel.error, panel.error
        assert str(maps.resolve()) not in panel.error  # the server's own paths stay on the server
        assert session.learner is learner


def test_a_map_of_another_scene_rebuilds_the_scene(app, sandbox):
    """A map saved for the slider arm (its own work space, cameras, a 5x6x3 lattice) loads into
    an app showing arm3: the robot, work-space box, frustums and views follow it."""
    from vmc import Learner

    panel, session = app.panel, app.session
    panel.learn.robot.value = "arm3"
    app.push()
    name, config = slider_robot()
    other = Learner(config.replace(lattice_shape=(5, 6, 3), seeds=(4,)))
    other.step(100)
    load_through_the_panel(panel, sandbox, other, "slider-small.npz")
    assert session.robot == name and session.seed == 4 and session.learner.L == other.L
    app.push()
    assert app.scene.world_key == (other.world.cameras, config.workspace, (5, 6, 3), "lattice")
    assert len(app.scene.views.edges) == 4 * 6 * 3 + 5 * 5 * 3 + 5 * 6 * 2
    np.testing.assert_allclose(app.scene.box.points.min(axis=(0, 1)), config.workspace.low, atol=1e-6)
    T = other.world.cameras.cameras[0].T_world_camera_opencv
    np.testing.assert_allclose(app.scene.frustums[0].position, T[:3, 3], atol=1e-6)
    assert app.scene.urdf_model is session.learner.world.arm.urdf
    assert panel.learn.robot.value == name and panel.learn.seed.value == 4
    assert len(app.session.snapshot().w) == 90
    panel.learn.robot.value = "arm3"  # back to the book's scene
    app.push()
    assert app.scene.world_key[2] == (7, 12, 4) and session.seed == 4


def test_a_map_of_several_networks_loads_its_first_alone(app, sandbox):
    """A map of 3 networks (vmc curve --save-final with 3 seeds): the app trains network 0 only,
    as it would have gone on in the whole, and says so."""
    from vmc import Config, Learner

    panel, session = app.panel, app.session
    panel.learn.robot.value = "arm3"
    whole = Learner(Config(arm=session.learner.config.arm, seeds=(7, 8, 9)))
    whole.step(150)
    load_through_the_panel(panel, sandbox, whole, "three.npz")
    assert session.learner.K == 1 and session.seed == 7 and session.learner.t == 150
    assert "the first of its 3 networks" in session.snapshot().message
    session.step(20)
    whole.step(20)
    np.testing.assert_array_equal(session.learner.theta[0], whole.theta[0])


# --- camera nudges -------------------------------------------------------------------------------


def test_nudge_moves_camera_2_in_the_world_and_the_scene(app):
    panel, session = app.panel, app.session
    panel.learn.robot.value = "arm3"
    click(panel.learn.reset_button)
    session.step(100)
    world = session.learner.world
    base = world.cameras
    panel.cameras.nudge_shift.value = (0.03, -0.01, 0.0)
    panel.cameras.nudge_turn.value = (3.0, -1.0)
    click(panel.cameras.nudge_button)
    moved = base.cameras[1].moved(0.03, -0.01, 0.0, 3.0, -1.0)
    assert panel.error == "" and world.cameras.cameras[1] == moved and world.cameras.cameras[0] == base.cameras[0]
    x = np.array([[0.3, 0.1, 0.1]])
    np.testing.assert_allclose(world.look(x)[0, 2:], moved.project(x)[0])  # what the learner sees
    assert session.learner.t == 100  # the learner is not told, nor trained
    app.push()
    T = moved.T_world_camera_opencv
    np.testing.assert_allclose(app.scene.frustums[1].position, T[:3, 3], atol=1e-6)
    R = np.asarray(app.scene.frustums[1].wxyz)
    import viser.transforms as vtf
    np.testing.assert_allclose(vtf.SO3(R).as_matrix(), T[:3, :3], atol=1e-6)
    assert app.scene.views.cameras[1] == moved  # the views are drawn through the moved camera
    assert session.snapshot().marks[-1] == (100, "camera")
    assert "camera 2 moved" in panel.top.status.content
    click(panel.cameras.nudge_button)  # nudges add up
    assert world.cameras.cameras[1] == moved.moved(0.03, -0.01, 0.0, 3.0, -1.0)
    click(panel.cameras.restore_cameras_button)
    assert world.cameras == base and not world.cameras_moved
    app.push()
    T = base.cameras[1].T_world_camera_opencv
    np.testing.assert_allclose(app.scene.frustums[1].position, T[:3, 3], atol=1e-6)


@pytest.mark.parametrize("shift, turn, problem", [
    ((math.nan, 0.0, 0.0), (0.0, 0.0), "finite"),
    ((5.0, 0.0, 0.0), (0.0, 0.0), "at most"),
    ((0.0, 0.0, 0.0), (90.0, 0.0), "at most 30"),
    ((0.0, -0.68, 0.0), (0.0, 0.0), "would not see"),
])
def test_impossible_nudges_are_refused(app, shift, turn, problem):
    panel, world = app.panel, app.session.learner.world
    cameras = world.cameras
    panel.cameras.nudge_shift.value = shift
    panel.cameras.nudge_turn.value = turn
    click(panel.cameras.nudge_button)
    assert problem in panel.error and world.cameras == cameras
    panel.cameras.nudge_shift.value, panel.cameras.nudge_turn.value = (0.02, 0.0, 0.0), (2.0, 0.0)


# --- the next network's options ------------------------------------------------------------------


def test_options_shape_the_next_network(app):
    panel, session = app.panel, app.session
    panel.learn.robot.value = "arm3"
    try:
        panel.beyond.sensor.value = "pixel centres"
        panel.beyond.pixels.value = 256
        panel.beyond.noise.value = 0.5
        panel.beyond.relearn.value = True
        panel.beyond.rapid.value = True
        panel.beyond.input_map.value = "neural gas"
        assert panel.error == "" and session.learner.config.input_map == "lattice"  # at Reset only
        click(panel.learn.reset_button)
        config = session.learner.config
        assert config.input_map == "gas" and config.relearn is not None and config.rapid is not None
        assert session.learner.rapid is not None
        assert config.sensors[0].pixels == 256 and config.sensors[1].noise_std == 0.5
        assert session.learner.world.sensors is not None
        session.step(20)
        app.push()
        assert len(app.scene.views.edges) == 0  # a neural gas has no lattice edges to draw
        assert "neural gas" in panel.beyond.options_text.content and "rapid learning" in panel.beyond.options_text.content
        for handle, value in ((panel.beyond.pixels, -5), (panel.beyond.pixels, 1), (panel.beyond.noise, -1.0), (panel.beyond.noise, math.nan)):
            options = session.snapshot().options
            handle.value = value
            assert panel.error and session.snapshot().options == options
            app.push()
            assert handle.value == getattr(options, "pixels" if handle is panel.beyond.pixels else "noise_px")
    finally:
        panel.beyond.sensor.value = "ideal (no pixels)"
        panel.beyond.relearn.value = False
        panel.beyond.rapid.value = False
        panel.beyond.input_map.value = "Kohonen lattice (book)"
        click(panel.learn.reset_button)
    assert session.learner.config.sensors is None and session.learner.config.input_map == "lattice"


@pytest.mark.parametrize("kind", SENSOR_KINDS)
def test_the_options_of_a_configuration_are_the_ones_it_was_built_with(kind):
    """What a loaded map shows in the panel, and what Reset then builds: every sensor kind."""
    from vmc import Config

    options = Options(sensor=kind, pixels=300, noise_px=0.2, relearn=True, input_map="gas", rapid=True)
    config = Config(lattice_shape=(3, 4, 2)).replace(**options.changes())
    expected = options if kind != "ideal" else Options(relearn=True, input_map="gas", rapid=True)
    assert Options.of(config) == expected
    assert (config.sensors is None) == (kind == "ideal")
    if kind != "ideal":
        assert config.sensors[0].mode == kind and "300 px sensors" in options.describe()


# --- GUI value checks ----------------------------------------------------------------------------


def test_impossible_gui_values_are_one_line_and_change_nothing(app):
    panel, session = app.panel, app.session
    cases = [
        (panel.learn.seed, -1, "seed"), (panel.learn.seed, 2**33, "seed"),
        (panel.schedules.t_max, 0.0, "t_max"), (panel.schedules.t_max, -100.0, "t_max"), (panel.schedules.t_max, math.nan, "t_max"),
        (panel.schedules.t_max, math.inf, "t_max"),
        (panel.schedules.schedule_inputs["eps_initial"], -0.5, "eps"), (panel.schedules.schedule_inputs["eps_final"], math.nan, "eps"),
        (panel.schedules.schedule_inputs["sigma_final"], 0.0, "sigma"), (panel.schedules.schedule_inputs["eps_out_initial"], 3.0, "eps_out"),
        (panel.learn.speed, math.nan, "speed"), (panel.learn.speed, -2.0, "speed"), (panel.learn.speed, 9.0, "speed"),
    ]
    for handle, value, word in cases:
        learner, schedules, seed = session.learner, session.snapshot().schedules, session.seed
        speed, before = session.snapshot().speed, handle.value
        handle.value = value
        assert word in panel.error and "\n" not in panel.error, (value, panel.error)
        snap = session.snapshot()
        assert session.learner is learner and snap.schedules == schedules and snap.seed == seed
        assert snap.speed == speed
        app.push()
        assert "⚠" in panel.top.status.content
        assert handle.value == before  # the input shows the session's value again


# --- view-only -----------------------------------------------------------------------------------


def test_view_only_disables_and_refuses_every_control(sandbox):
    maps = sandbox / "maps-view-only"
    app = App(port=0, environment_map=False, maps_dir=str(maps), view_only=True)
    try:
        panel, session = app.panel, app.session
        session.step(5)
        app.push()
        learner, t, w = session.learner, session.learner.t, session.learner.w.copy()
        snap = session.snapshot()
        assert len(panel.controls) >= 30
        assert all(h.disabled for h in panel.controls)
        assert not panel.reach.drag.visible
        initial = {id(h): h.value for h in panel.controls}
        fired = 0
        for handle in panel.controls:  # every control: inputs get a new value, buttons a click
            kind = type(handle).__name__
            if kind == "GuiButtonHandle":
                click(handle)
            elif kind == "GuiCheckboxHandle":
                handle.value = not handle.value
            elif kind == "GuiDropdownHandle":
                if len(handle.options) < 2:
                    continue
                handle.value = next(o for o in handle.options if o != handle.value)
            elif kind == "GuiTextHandle":
                handle.value = handle.value + "-x"
            elif kind in ("GuiVector2Handle", "GuiVector3Handle"):
                handle.value = tuple(v + 0.1 for v in handle.value)
            else:  # sliders and numbers
                handle.value = handle.value / 2 if handle.value > 1 else handle.value + 1
            fired += 1
        assert panel.reach.reach_to((0.3, 0.1, 0.1)) is None
        after = session.snapshot()
        assert session.learner is learner and learner.t == t and np.array_equal(learner.w, w)
        assert not after.running and not after.extended and not after.cameras_moved
        assert (after.schedules, after.robot, after.seed, after.options, after.speed) == \
            (snap.schedules, snap.robot, snap.seed, snap.options, snap.speed)
        assert session.snapshot().reach is None and after.path is None
        assert not maps.exists()
        # Inputs only read by other controls (the nudge vectors, the map name, display toggles) have
        # no callback of their own; every other one was refused.
        assert fired >= 30 and panel.refused >= fired - 6 and panel.error == ""
        changed = [(h.label, h.value) for h in panel.controls
                   if h.value != initial[id(h)] and type(h).__name__ != "GuiButtonHandle"]
        assert not changed  # even display toggles are put back
        app.push()
        assert panel.learn.run_button.disabled and panel.learn.pause_button.disabled
    finally:
        app.close()


def test_startup_warning_when_open_to_the_network():
    assert startup_warning("127.0.0.1", False) is None and startup_warning("localhost", False) is None
    assert startup_warning("0.0.0.0", True) is None
    text = startup_warning("0.0.0.0", False, "maps")
    assert "--view-only" in text and "maps/" in text and "nothing else" in text


# --- any robot -----------------------------------------------------------------------------------


def test_custom_urdf_flags_start_a_session_with_that_arm():
    name, config = slider_robot()
    # named after the URDF's robot and where it came from: never a bundled or gallery arm's name
    assert name == "slider (--urdf)" and Path(config.arm).name == "slider.urdf" and config.ee_link == "tool"
    session = Session(name, 2, robots={name: config}, eval_targets=20)
    try:
        assert session.robot == name and session.robots[:3] == ("arm3", "arm5", name)  # then the gallery's, if installed
        lrn = session.learner
        assert lrn.config.arm == config.arm and lrn.config.workspace == config.workspace and lrn.config.seeds == (2,)
        assert lrn.world.arm.prismatic.any()  # the slider's prismatic joint
        session.step(20)
        session.reset(robot="arm3")
        assert session.learner.L == 3 and session.learner.config.arm == "arm3"
    finally:
        session.close()


def test_config_file_flag():
    if not SLIDER_TOML.is_file():
        pytest.skip("examples/slider.toml is not there")
    name, config = custom_robot(parse_args(["--config", str(SLIDER_TOML), "--seed", "3"]))
    assert name == "slider (slider.toml)" and config.seeds == (3,) and config.schedules.eps.t_max == 3000
    assert config.ee_link == "tool"


@pytest.mark.parametrize("argv, problem", [
    (["--urdf", "no/such.urdf", "--ee-link", "tool"], "no/such.urdf"),
    (["--urdf", str(SLIDER_URDF), "--ee-link", "no_such_link"], "no_such_link"),
    (["--config", "no_such.toml"], "not found"),
])
def test_bad_robot_flags_exit_2_with_one_line(capsys, argv, problem):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("python -m app: error:") and problem in err and "\n" not in err


@pytest.mark.parametrize("argv", [["--ee-link", "tool"], ["--auto-scene"], ["--seed", str(2**33)],
                                  ["--maps", __file__]])
def test_flag_combinations_that_make_no_sense(argv):
    with pytest.raises(SystemExit):
        parse_args(argv)


@pytest.mark.parametrize("argv, line", [
    (["--port", "99999"], "--port must be in 0..65535, got 99999"),
    (["--seed", "x"], "argument --seed: invalid int value: 'x'"),
    (["--no-such-flag"], "unrecognized arguments: --no-such-flag"),
])
def test_a_bad_flag_is_one_line_without_the_usage(capsys, argv, line):
    """Once argparse's four lines of usage came first."""
    with pytest.raises(SystemExit) as exc:
        parse_args(argv)
    assert exc.value.code == 2
    assert capsys.readouterr().err == f"python -m app: error: {line} (see 'python -m app --help')\n"


# --- in a real browser (pytest -m browser) ------------------------------------------------------


@pytest.mark.browser
def test_browser_view_only_page_and_maps_folder(tmp_path):
    """A view-only page shows disabled buttons; a normal page saves a map typed into the Maps folder."""
    from test_browser import CHROMIUM, FLAGS, need_browser, open_app, wait_until

    need_browser()  # fails in CI without Chromium or Playwright
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=FLAGS, headless=True)
        try:
            app = App(port=0, environment_map=False, view_only=True, maps_dir=str(tmp_path / "vo"))
            try:
                page = open_app(browser, app)
                for name in ("Step", "Run", "Reset"):
                    assert page.get_by_role("button", name=name).is_disabled()
                page.get_by_text("Cameras", exact=True).click()  # the tab that holds the camera nudge
                assert page.get_by_role("button", name="Nudge camera 2").is_disabled()
                page.close()
            finally:
                app.close()
            app = App(port=0, environment_map=False, maps_dir=str(tmp_path / "maps"))
            try:
                page = open_app(browser, app)
                page.get_by_text("Maps", exact=True).click()
                # viser's text input is not tied to its label: take the innermost row holding both.
                row = page.locator("div").filter(has=page.locator("label", has_text="Map name")) \
                    .filter(has=page.locator("input")).last
                field = row.locator("input").first
                field.fill("from-the-page")
                field.press("Enter")
                assert wait_until(lambda: app.panel.maps.map_name.value == "from-the-page")
                page.get_by_role("button", name="Save map").click()
                assert wait_until(lambda: (tmp_path / "maps" / "from-the-page.npz").is_file())
                page.close()
            finally:
                app.close()
        finally:
            browser.close()
