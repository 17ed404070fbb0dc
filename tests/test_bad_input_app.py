"""Raw websocket values from a client that is not a browser: each is refused in one line (and
nothing changes) or applied exactly as the browser's own would be. A real websocket client talks
to the running server. Also: bounded text, map names, robots from a map, sliders, the host."""

from __future__ import annotations

import json
import threading
import time

from types import SimpleNamespace

import msgspec

import numpy as np
import pytest
import viser
from websockets.sync.client import connect

from vmc import Config, Learner, Schedules
from vmc.io.maps import save_learner

from app.guard import bind_problem, bounded, value_problem
from app.panel import Panel
from app.server import App
from app.tabs.schedules import slider_top
from helpers import wait_until


WIDE = "arm3, wide σ"


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    # Started with a valid configuration beyond the sliders' default range (σ initial 8, t_max 0.5):
    # once "add_slider: initial_value (8.0) is outside of [min, max] = [0.0, 6.0]".
    wide = Config(schedules=Schedules.from_values(t_max=0.5, sigma_initial=8.0))
    app = App(port=0, environment_map=False, robots={WIDE: wide}, robot=WIDE,
              maps_dir=tmp_path_factory.mktemp("maps"))
    yield app
    app.close()


def test_a_configuration_beyond_the_sliders_starts(app):
    sigma = app.panel.schedules.schedule_inputs["sigma_initial"]
    assert sigma.value == 8.0 and sigma.max == 20.0 and app.panel.schedules.t_max.value == 0.5
    assert slider_top(6.0, 3.0) == 6.0 and slider_top(6.0, 1000.0) == 2000.0


def test_a_map_names_only_robots_of_the_app(app, tmp_path):
    from test_bad_input_maps import _header_of, _members, _npy, _write

    good = save_learner(Learner(Config(lattice_shape=(3, 4, 2))), tmp_path / "good")
    header = _header_of(good)
    header["config"]["fields"]["arm"] = "/etc/passwd"
    members = _members(good)
    members["header.npy"] = _npy(np.array(json.dumps(header)))
    _write(app.panel.maps.maps_dir / "evil.npz", members)
    robots = app.session.snapshot().robots
    assert app.panel.maps.load_map("evil") is None
    assert "learned with arm '/etc/passwd', which is not one of this app's robots" in app.panel.error
    assert app.session.snapshot().robots == robots and app.session.robot == WIDE


def test_map_names_are_saved_as_they_are_listed_and_loaded(app):
    panel = app.panel
    assert panel.maps.save_map("x.") is None and "no leading or trailing dot" in panel.error
    written = panel.maps.save_map("UPPER.NPZ")
    assert written.name == "UPPER.npz" and "UPPER.npz" in panel.maps._list_maps()
    assert panel.maps.load_map("UPPER.NPZ") is not None and panel.error == ""


CAMERA = {"type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0], "position": [1.0, -0.8, 0.6], "fov": 0.9,
          "near": 0.01, "far": 100.0, "image_height": 850, "image_width": 1400, "look_at": [0.3, 0.0, 0.1],
          "up_direction": [0.0, 0.0, 1.0]}  # what a browser sends first: viser counts a client from it


class Client:
    """A websocket client speaking viser's wire format, reading (and dropping) what the server sends;
    `path`: the websocket path it connects to (a control token's, app/audience.py)."""

    def __init__(self, port: int, path: str = ""):
        self.ws = connect(f"ws://127.0.0.1:{port}{path}", subprotocols=[f"viser-v{viser.__version__}"],
                          max_size=None, compression=None)
        self._reader = threading.Thread(target=self._drain, daemon=True)
        self._reader.start()
        self.ws.send(msgspec.msgpack.encode(CAMERA))

    def _drain(self):
        try:
            while True:
                self.ws.recv()
        except Exception:
            pass

    def send(self, kind: str, **fields):
        self.ws.send(msgspec.msgpack.encode({"type": kind, **fields}))

    def close(self):
        self.ws.close()


def _uuid(handle) -> str:
    return handle._impl.uuid


def _settle(app, count: int):
    assert wait_until(lambda: app.guard.refused + app.guard.accepted >= count, 10, poll=0.01)
    time.sleep(0.05)


def test_raw_websocket_values_are_refused_in_one_line_or_applied(app):
    panel = app.panel
    move, turn, sigma = panel.cameras.nudge_shift, panel.cameras.nudge_turn, panel.schedules.schedule_inputs["sigma_initial"]
    cases = [  # (handle, value sent, applied?)
        (move, [0.01, 0.0, 0.0, 5.0], False),  # 4 elements: once a TypeError in shift_camera
        (move, [0.01, 0.0], False),  # 2: once shifted the yaw into dz
        (move, ["a", 0, 0], False), (move, [float("nan"), 0, 0], False), (move, [True, 0, 0], False),
        (move, "0.01,0,0", False), (move, None, False), (move, {"x": 1}, False),
        (move, [0.015, 0.0, 0.005], True),
        (turn, [1, 2, 3], False), (turn, [float("inf"), 0], False), (turn, [1.5, 0.5], True),
        (sigma, "3", False), (sigma, [3.0], False), (sigma, float("nan"), False), (sigma, 1e308, False),
        (sigma, -1.0, False), (sigma, True, False), (sigma, 2.5, True),
        (panel.cameras.show_crosses, 1, False), (panel.cameras.show_crosses, "yes", False), (panel.cameras.show_crosses, [], False),
        (panel.cameras.show_crosses, True, True),
        (panel.learn.robot, "/etc/passwd", False), (panel.learn.robot, 3, False), (panel.learn.robot, ["arm3"], False),
        (panel.maps.map_name, 5, False), (panel.maps.map_name, "x" * 10_000, False), (panel.maps.map_name, "fine-name", True),
        (panel.learn.seed, "1", False), (panel.learn.seed, -1, False), (panel.learn.seed, float("inf"), False), (panel.learn.seed, 2.0, True),
        (panel.learn.speed, 99.0, False), (panel.learn.speed, 3.0, True),
    ]
    client = Client(app.port)
    # Refusals are read as the guard tells them: an accepted value's callback runs later on viser's
    # thread pool, and a command that succeeds clears the page's message line.
    heard = []
    told = app.guard.on_refused
    app.guard.on_refused = lambda line: (heard.append(line), told(line))
    try:
        before = app.guard.refused + app.guard.accepted
        sent = 0
        for handle, value, applied in cases:
            old, lines = handle.value, len(heard)
            client.send("GuiUpdateMessage", uuid=_uuid(handle), updates={"value": value})
            sent += 1
            _settle(app, before + sent)
            if applied:
                assert handle.value == (tuple(value) if isinstance(value, list) else value), (handle.label, value)
                assert len(heard) == lines
            else:
                assert handle.value == old, (handle.label, value)
                assert len(heard) == lines + 1, (handle.label, value)
                assert heard[-1].startswith("refused a client's input: ") and "\n" not in heard[-1]
                assert len(bounded(heard[-1])) <= 300
        # other properties than the value (re-enabling a control), unknown ids, a malformed update
        for updates in ({"disabled": False}, {"value": 1.0, "max": 1e9}):
            client.send("GuiUpdateMessage", uuid=_uuid(sigma), updates=updates)
            sent += 1
            _settle(app, before + sent)
            assert "may change only an element's value" in heard[-1]
        client.send("GuiUpdateMessage", uuid=["not", "text"], updates={"value": 1})
        sent += 1
        for position in ([0.3, 0.1], [float("nan"), 0, 0], [float("inf"), 0, 0]):
            client.send("TransformControlsUpdateMessage", name="/drag", wxyz=[1.0, 0.0, 0.0, 0.0], position=position)
            sent += 1
        _settle(app, before + sent)
        assert "[0.3, 0.1] does not match" in heard[-3]  # viser's decoder sees the wrong length
        assert all("position takes 3 finite numbers" in line for line in heard[-2:]), heard[-2:]
        # what viser's own decoder cannot read (once a traceback, and the connection closed)
        for position in ("0.3,0,0.1", ["a", "b", "c"]):
            client.send("TransformControlsUpdateMessage", name="/drag", wxyz=[1.0, 0.0, 0.0, 0.0], position=position)
            sent += 1
            _settle(app, before + sent)
            assert "TransformControlsUpdateMessage that does not decode" in heard[-1] and "\n" not in heard[-1]
        client.send("NoSuchMessage", x=1)
        sent += 1
        _settle(app, before + sent)
        assert "a NoSuchMessage that does not decode (no such message type)" in heard[-1]
        # accepted values reached the panel's callbacks: σ initial is the session's 2.5, the seed 2
        assert wait_until(lambda: app.session.snapshot().schedules.sigma.initial == 2.5, 10)
        assert wait_until(lambda: app.session.snapshot().seed == 2, 10)
        # once they are done, a refusal is what the page's message line shows
        time.sleep(0.5)
        client.send("GuiUpdateMessage", uuid=_uuid(sigma), updates={"value": float("nan")})
        sent += 1
        _settle(app, before + sent)
        assert panel.error.startswith("refused a client's input: ") and "\n" not in panel.error
        assert len(panel.error) <= 300
        counted = app.guard.refused + app.guard.accepted - before
        refused = sum(not applied for _, _, applied in cases) + 2 + 1 + 3 + 3 + 1
        print(f"\n{counted} raw websocket values: {refused} refused in one line, {counted - refused} applied")
        assert counted == sent
        # and the page keeps working: a valid nudge moves camera 2 by what was accepted
        panel.cameras.nudge()
        assert app.session.snapshot().cameras_moved
    finally:
        app.guard.on_refused = told
        client.close()
        app.session.restore_cameras()


def test_value_checks_follow_the_element():
    class Slider:
        value, label, min, max = 1.0, "σ", 0.0, 6.0
        props = None

    Slider.props = Slider
    assert value_problem(Slider, 2.0) is None
    assert "in [0.0, 6.0]" in value_problem(Slider, 7.0)


def test_text_the_page_shows_is_bounded():
    assert len(bounded("x" * 10_000_000)) == 300 and "\n" not in bounded("a\nb")

    class Snap:
        history = (np.array([]), np.array([]), np.array([]))
        t, running, rate, robot, seed, extended, message = 0, False, 0.0, "arm3", 0, False, "m" * 10_000_000
        reach = None

    Snap.message_at, Snap.reach_target, Snap.reach_at = 1.0, None, 0.0
    # the panel's message-line state: nothing said yet
    shown = SimpleNamespace(_error="", _error_at=-1.0, _said_here="", _said_here_at=-1.0)
    assert len(Panel._message_line(shown, Snap)) <= 300
    shown._error, shown._error_at = "e" * 10_000_000, 2.0
    assert len(Panel._message_line(shown, Snap)) <= 302  # "⚠ " and the bounded error


def test_an_unbindable_host_is_one_line():
    assert "not an address of this machine" in bind_problem("256.1.1.1", 0)
    assert "cannot listen there" in bind_problem("8.8.8.8", 0)
    assert bind_problem("127.0.0.1", 0) is None


def test_repeated_commands_never_pile_up():
    from app.guard import LatestWins

    started, release, seen = threading.Event(), threading.Event(), []

    def slow(event):
        seen.append(event)
        started.set()
        release.wait(5)

    class Event:  # what viser hands a callback for a client's message
        def __init__(self, n):
            self.n, self.client_id = n, 7

        def __eq__(self, other):
            return self.n == other

    gate = LatestWins(slow)
    first = threading.Thread(target=gate, args=(Event(0),))
    first.start()
    assert started.wait(5)
    for event in range(1, 1001):  # a storm while the first call runs: each returns at once
        assert gate(Event(event)) is None
    release.set()
    first.join(5)
    assert seen == [0, 1000] and gate.dropped == 999  # the latest ran, the 999 between were dropped


def test_a_refusal_or_a_change_elsewhere_leaves_a_value_just_sent_alone(app):
    """Inputs show the session's values again only where they changed, or were refused: a value a
    client has just sent, whose callback has not run yet, is not overwritten meanwhile (a refused
    σ in the same moment, or a new seed from another tab, once put the speed slider back)."""
    panel = app.panel
    sigma, speed = panel.schedules.schedule_inputs["sigma_initial"], panel.learn.speed
    with app._push_lock:  # the app's loop waits; this test does what its next push would
        panel._sync_inputs(app.session.snapshot())
        shown_sigma, shown_speed = sigma.value, speed.value
        panel.syncing = True  # the value arrives; its callback is still to run
        speed.value = shown_speed - 1.0
        sigma.value = 0.5  # and the page shows the refused σ until the next push
        panel.syncing = False
        panel.schedules._set_schedule("sigma_initial", -1.0)  # refused
        assert "σ" in panel.error or "sigma" in panel.error
        panel._sync_inputs(app.session.snapshot())
        assert sigma.value == shown_sigma  # the refused group shows the session's value again
        assert speed.value == shown_speed - 1.0  # the other input keeps the value just sent
        robots, robot, seed, options, last_speed = panel._synced
        panel._synced = (robots, robot, seed + 1, options, last_speed)  # the seed changed elsewhere
        panel._sync_inputs(app.session.snapshot())
        assert panel.learn.seed.value == seed and speed.value == shown_speed - 1.0
        panel.show_again()  # a refusal of no particular group: every input shows the session again
        panel._sync_inputs(app.session.snapshot())
        assert speed.value == shown_speed and sigma.value == shown_sigma
    panel.error = ""


def test_a_refused_value_is_sent_back_as_the_value_in_force(app, tmp_path):
    """A 300-character map name (once left in the sender's box while Save used the name before
    it), a camera move of [1e308, 0, 0] (once accepted, refused only at the Nudge with a
    RuntimeWarning): each refused in one line, and the client that sent it is sent the value in
    force, which is also what the app then uses."""
    panel = app.panel
    name, move = panel.maps.map_name, panel.cameras.nudge_shift
    name.value, move.value = "kept-name", (0.02, 0.0, 0.0)
    client = Client(app.port)
    try:
        told = app.guard.on_refused
        assert wait_until(lambda: len(app.server.get_clients()) >= 1)
        sent_back = []
        for handle in list(app.server.get_clients().values()):
            connection = handle._websock_connection
            queue = connection.queue_message
            connection.queue_message = lambda m, queue=queue: (sent_back.append(m), queue(m))
        heard = []
        app.guard.on_refused = lambda line: (heard.append(line), told(line))
        before = app.guard.refused
        client.send("GuiUpdateMessage", uuid=_uuid(name), updates={"value": "n" * 300})
        client.send("GuiUpdateMessage", uuid=_uuid(move), updates={"value": [1e308, 0.0, 0.0]})
        assert wait_until(lambda: app.guard.refused == before + 2, 10, poll=0.01)
        assert heard == ["refused a client's input: 'Map name' takes at most 200 characters, got 300",
                         "refused a client's input: 'Move dx, dy, dz' takes numbers in [(-0.7, -0.7, -0.7), "
                         "(0.7, 0.7, 0.7)], got [1e+308, 0.0, 0.0]"]
        back = [(m.uuid, m.updates) for m in sent_back if isinstance(m, viser._messages.GuiUpdateMessage)]
        assert back == [(_uuid(name), {"value": "kept-name"}), (_uuid(move), {"value": (0.02, 0.0, 0.0)})]
        assert name.value == "kept-name" and move.value == (0.02, 0.0, 0.0)
    finally:
        app.guard.on_refused = told
        client.close()
    assert panel.maps.save_map(name.value).name == "kept-name.npz"  # what the box shows is what is saved


def test_a_nudge_beyond_the_work_space_is_one_line_without_a_warning():
    import warnings

    from vmc import World

    world = World.from_config(Config())
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # once "RuntimeWarning: overflow encountered in dot"
        for move in ((1e308, 0, 0), (1e308, 1e308, 1e308)):
            with pytest.raises(ValueError, match=r"^a nudge moves a camera by at most 0.7 \(the work space's size\), got "):
                world.shift_camera(1, *move)
    assert not world.cameras_moved


def test_frames_viser_cannot_handle_are_one_line_each_and_change_nothing(app, capfd):
    """Real sockets against the running server: a websocket text frame (once an AssertionError in
    viser and the connection closed 1011), a bare TCP connect and close, a request line that is not
    HTTP, a 100 kB header (once "opening handshake failed" and three chained tracebacks each): one
    line each in the log, and the app, and the connection that sent the text, go on."""
    import socket

    capfd.readouterr()
    port, said, refused = app.port, app.connection_log.count, app.guard.refused
    client = Client(port)
    try:
        client.ws.send("hello")
        assert wait_until(lambda: app.guard.refused == refused + 1, 10, poll=0.01)
        for payload in (b"", b"GARBAGE \x00\xff nonsense\r\n\r\n",
                        b"GET / HTTP/1.1\r\nHost: x\r\nX-Big: " + b"a" * 100_000 + b"\r\n\r\n"):
            with socket.create_connection(("127.0.0.1", port)) as raw:
                raw.sendall(payload)
                if payload:
                    raw.settimeout(10)
                    try:
                        raw.recv(100)  # the server's answer: it drops the connection
                    except OSError:
                        pass
            expected = said + (1 if not payload else 2 if payload.startswith(b"GARBAGE") else 3)
            assert wait_until(lambda: app.connection_log.count == expected, 10, poll=0.01)
        # the connection that sent the text goes on: its next value is applied
        sigma = app.panel.schedules.schedule_inputs["sigma_initial"]
        client.send("GuiUpdateMessage", uuid=_uuid(sigma), updates={"value": 2.25})
        assert wait_until(lambda: sigma.value == 2.25, 10)
    finally:
        client.close()
    lines = [line for line in capfd.readouterr().err.splitlines() if line.strip()]
    assert "Traceback" not in "\n".join(lines)
    refusals = [line for line in lines if "refused a" in line]
    assert refusals[0].startswith("vmc app: client ") and refusals[0].endswith(
        ": refused a client's input: a text frame (5 characters; viser reads binary frames only)")
    assert [line.split(": ", 2)[2] for line in refusals[1:]] == [
        "did not receive a valid HTTP request (connection closed while reading HTTP request line; stream ends "
        "after 0 bytes, before end of line)",
        "did not receive a valid HTTP request (unsupported protocol; expected HTTP/1.1: GARBAGE \\x00\\xff nonsense)",
        "did not receive a valid HTTP request (line too long; read 100009 bytes, expected no more than 8192 bytes)"]
    assert all(line.startswith("vmc app: refused a connection from 127.0.0.1:") for line in refusals[1:])
    app.session.step(1)  # and the app goes on
    assert app.session.snapshot().t >= 1
