"""What the app sends is finite (app/outgoing.py): non-finite values forced into the learner, the
scene and the panel never reach the browser, and the page still loads (once an `Infinity` in a
mesh's glTF JSON made every new tab a white page)."""

from __future__ import annotations

import io
import math
import threading

import msgspec
import numpy as np
import pytest
import trimesh
import viser
import zstandard
from websockets.sync.client import connect

from app.outgoing import EMPTY_GLB, LIMIT, glb_is_finite
from app.server import App
from helpers import wait_until
from test_bad_input_app import CAMERA  # what a browser sends first
from test_browser import browser  # noqa: F401  (the module's Chromium, a fixture)


@pytest.fixture(scope="module")
def app():
    app = App(port=0, environment_map=False)
    yield app
    app.close()


class Tab:
    """A new tab as the server sees it (a websocket client), decoding every frame it receives:
    the msgpack part (numbers, bytes such as glTF) and the binary arrays after it."""

    def __init__(self, port: int):
        self.ws = connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"], max_size=None,
                          compression=None)
        self.messages: list[dict] = []
        self.arrays: list[tuple[str, np.ndarray]] = []  # (message type, array)
        self.lock = threading.Lock()
        threading.Thread(target=self._read, daemon=True).start()
        self.ws.send(msgspec.msgpack.encode(CAMERA))

    def _read(self):
        try:
            while True:
                self._decode(self.ws.recv())
        except Exception:
            pass

    def _decode(self, raw: bytes):
        size, packed = int.from_bytes(raw[:8], "little"), int.from_bytes(raw[8:16], "little")
        frame = msgspec.msgpack.decode(zstandard.ZstdDecompressor().decompress(raw[16:16 + packed], size))
        offset, buffers = 16 + packed, []
        for n in frame["binaryBufferLengths"]:
            offset += -offset % 8
            buffers.append(raw[offset:offset + n])
            offset += n
        with self.lock:
            for m in frame["messages"]:
                self.messages.append(m)
                for placeholder in _placeholders(m):
                    array = np.frombuffer(buffers[placeholder["__binary_index"]], np.dtype(placeholder["dtype"]))
                    self.arrays.append((m["type"], array))

    def problems(self) -> list[str]:
        """Every number received that is not finite or beyond LIMIT (a uPlot's +inf gaps aside)."""
        out = []
        with self.lock:
            for m in self.messages:
                out += [f"{m['type']}: {x}" for x in _numbers(m) if not (math.isfinite(x) and abs(x) <= LIMIT)]
                out += [f"{m['type']}: glTF" for b in _bytes(m) if b[:4] == b"glTF" and not glb_is_finite(b)]
            for kind, a in self.arrays:
                if a.dtype.kind == "f":
                    bad = ~(np.abs(a.astype(float)) <= LIMIT)
                    if "Uplot" in kind or kind == "GuiUpdateMessage":
                        bad &= a != np.inf
                    out += [f"{kind}: array {a[bad][:3]}"] if bad.any() else []
        return out

    def close(self):
        self.ws.close()


def _walk(v):
    if isinstance(v, dict):
        for x in v.values():
            yield from _walk(x)
    elif isinstance(v, (list, tuple)):
        for x in v:
            yield from _walk(x)
    else:
        yield v


def _placeholders(m):
    if isinstance(m, dict):
        if "__binary_index" in m and "dtype" in m:
            yield m
        for x in m.values():
            yield from _placeholders(x)
    elif isinstance(m, (list, tuple)):
        for x in m:
            yield from _placeholders(x)


def _numbers(m):
    return [v for v in _walk(m) if isinstance(v, float)]


def _bytes(m):
    return [bytes(v) for v in _walk(m) if isinstance(v, (bytes, bytearray, memoryview))]


def received(app) -> Tab:
    """A new tab, once it has been sent the whole scene and panel."""
    tab = Tab(app.port)
    assert wait_until(lambda: any(m["type"] == "ReplayDoneMessage" for m in list(tab.messages)), 20)
    return tab


def _glb_with(vertex) -> bytes:
    mesh = trimesh.Trimesh(vertices=[[0, 0, 0], [1, 0, 0], vertex], faces=[[0, 1, 2]], process=False)
    out = io.BytesIO()
    mesh.export(out, file_type="glb")
    return out.getvalue()


def test_values_written_past_the_app_writers_are_sent_finite(app):
    scene, gui = app.server.scene, app.server.gui
    before = app.outgoing.replaced
    scene.add_point_cloud("/test/cloud", np.array([[np.inf, 0, 0], [np.nan, 1, 1e200]]), (0, 0, 0))
    label = scene.add_label("/test/label", "x", position=(np.nan, 0.0, np.inf))
    glb = _glb_with([0, 1e200, 0])  # a float32 vertex of inf: "max":[..., Infinity] in the glTF JSON
    assert not glb_is_finite(glb)
    scene.add_glb("/test/mesh", glb)
    plot = gui.add_uplot(data=(np.arange(3.0), np.array([1.0, np.nan, np.inf])),
                         series=({"label": "x"}, {"label": "y"}), scales={"y": {"range": [0.0, np.inf]}})
    plot.data = (np.arange(3.0), np.array([np.inf, 2.0, np.nan]))
    number = gui.add_number("test number", 1.0)
    number.value = float("inf")

    tab = received(app)
    try:
        assert tab.problems() == []
        glbs = [b for m in tab.messages if m.get("name") == "/test/mesh" for b in _bytes(m)]
        assert glbs == [EMPTY_GLB]  # that mesh is not drawn
        plots = [a for kind, a in tab.arrays if kind in ("GuiUplotMessage", "GuiUpdateMessage") and len(a) == 3
                 and a.dtype.kind == "f" and a[1] == 2.0]
        # a gap in a plot is +inf (uPlot leaves it out; a NaN it would draw as a fall to the bottom)
        assert plots and plots[-1][0] == np.inf and plots[-1][2] == np.inf
    finally:
        tab.close()
    assert app.outgoing.replaced - before >= 6
    # The caller's own objects are never changed: the repair is a copy.
    assert not np.isfinite(label.position).all() and number.value == float("inf")
    number.remove()


def test_a_poisoned_learner_sends_only_finite_numbers(app):
    """A learner whose state, errors and arm went non-finite: nothing non-finite is queued, and the
    page's message line says what the scene does not draw."""
    session = app.session
    session.step(3)
    with session._lock:
        learner = session.learner
        learner.w[0, :5], learner.theta[0, :5], learner.A[0, :5] = np.inf, np.nan, np.inf
        session.history.add(learner.t, float("inf"), float("nan"))
        learner.world.extend_last_segment(1e200)  # past every check: as an overflowing map would
        session._arm_version += 1
    app.push()
    assert wait_until(lambda: "the arm is not drawn" in app.panel.error)
    tab = received(app)
    try:
        assert tab.problems() == []
    finally:
        tab.close()


@pytest.mark.browser
def test_the_page_loads_with_the_poisoned_state(app, browser):
    if "the arm is not drawn" not in app.panel.error:  # run alone
        test_a_poisoned_learner_sends_only_finite_numbers(app)
    errors = []
    page = browser.new_page(viewport={"width": 1400, "height": 850})
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(f"http://127.0.0.1:{app.port}")
    page.get_by_role("button", name="Step").wait_for(timeout=60_000)  # a white page has none
    assert wait_until(lambda: "the arm is not drawn" in page.inner_text("body"), timeout=20)
    assert not errors, errors[:3]
    page.close()
