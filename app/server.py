"""The app: a viser server, the learner session, the scene, the panel, and one push loop.

The push loop is the only writer to the scene: it takes a snapshot of the session (a short
lock), builds both camera views, and sends them with the arm pose as one frame, at `push_hz`;
while a recording runs (app/recording.py) each frame it draws is a frame of the recording. Each
tab is greeted, sized and framed by `app/pages.py`; who may act is `app/audience.py`'s, and every
message a client sends passes `app/guard.py` first.
Training runs in the session's learner process (`trainer.py`), so drawing never throttles it;
updates of the same property are latest-wins in viser, so a slow browser drops frames instead of
queueing them.
"""

from __future__ import annotations

import signal
import socket
import sys
import threading
import time
import traceback

import viser

from . import connection_log, outgoing
from .audience import TOKEN_PATH
from .commands.run import DEMO_SPEED
from .guard import MessageGuard, bounded
from .pages import Pages
from .panel import Panel
from .recording import Recorder
from .scene import NotDrawn, Scene
from .session import Session
from .words import error_text


class App:
    """A running visualiser. `App(port=0)` picks a free port: read `app.port`."""

    # Should the session train in this process (no learner process could start), its thread and
    # the push loop share one interpreter: hand the GIL over less often (every 20 ms, not 5) so
    # that training runs in longer stretches; drawing at 10 Hz and GUI callbacks do not notice.
    SWITCH_INTERVAL = 0.02

    def __init__(self, host: str = "127.0.0.1", port: int = 8080, robot: str = "arm3", seed: int = 0,
                 run: bool = False, push_hz: float = 10.0, environment_map: bool = True, verbose: bool = False,
                 robots: dict | None = None, maps_dir: str = "maps", view_only: bool = False, shadows: bool = True,
                 speed: float | None = DEMO_SPEED, token: str | None = None, record: str | None = None):
        """`robots`: extra robot choices, name -> vmc.Config (a custom URDF); `maps_dir`: the only
        folder Save and Load touch; `view_only`: every control disabled and refused server-side;
        `shadows`: start with shadows in the 3-D scene (a checkbox in the panel turns them off);
        `speed`: learning steps per second (the demo pace; None: as fast as it goes); `token`: only
        the tabs that enter it control, the others watch (app/audience.py); `record`: record the
        scene from the start into this file (.viser or .html), written when the app closes or the
        recording is stopped (app/recording.py)."""
        if not push_hz > 0:
            raise ValueError(f"push_hz must be > 0, got {push_hz}")
        sys.setswitchinterval(self.SWITCH_INTERVAL)
        self.session = Session(robot, seed, robots=robots, speed=speed)
        self.view_only = bool(view_only)
        self.server = viser.ViserServer(host=host, port=port, label="vmc: visuomotor coordination", verbose=verbose)
        self.outgoing = outgoing.install()  # every number sent is finite (app/outgoing.py)
        self.connection_log = connection_log.install()  # a connection it cannot handle: one line in the log
        self.server.gui.configure_theme(control_width="large", show_share_button=False)
        if not environment_map:
            self.server.scene.configure_environment_map(None)
        lrn = self.session.learner
        ws = lrn.config.workspace
        self.scene = Scene(self.server, lrn.world, lrn.config.lattice_shape, ws, lrn.config.input_map)
        self._stop = threading.Event()
        self.recorder = Recorder(self.server, record)
        self.panel = Panel(self.server, self.session, self.scene.views.crops, maps_dir=maps_dir, view_only=view_only,
                           shadows=shadows, token=token, recorder=self.recorder, fit_view=lambda c: self.pages.fit(c))
        self.pages = Pages(self.server, self.scene, self.panel.audience, self._stop)
        self.guard = MessageGuard(self.server, self._refused_input, self.panel.audience)  # every message checked first
        self.push_hz = push_hz
        self.pushes = 0
        self._last_key = None
        self._framed = None  # (robot, work space) the tabs' views were framed for
        self._reported = None  # the last drawing error written to the log
        self._push_lock = threading.Lock()
        self.push()
        self.pages.frame(self.server.initial_camera, aspect=1.2)
        self._thread = threading.Thread(target=self._push_loop, name="vmc-push", daemon=True)
        self._thread.start()
        if run:
            self.session.run()

    @property
    def ready_clients(self) -> set[int]:
        """The tabs whose loading notice has gone (their page is up)."""
        return self.pages.ready

    def _refused_input(self, line: str) -> None:
        self.panel.error = bounded(line)

    @property
    def port(self) -> int:
        return self.server.get_port()

    def push(self, force: bool = True) -> None:
        """Draw the session's current state once (the loop calls this with force=False; tests may too)."""
        with self._push_lock:
            snap = self.session.snapshot()
            panel, cameras = self.panel, self.panel.cameras
            key = (snap.t, snap.generation, snap.arm_version, snap.running, snap.message_id, panel.error,
                   cameras.show_crosses.value, cameras.show_tripods.value, snap.schedules, snap.rate > 0,
                   None if snap.reach_target is None else tuple(snap.reach_target), snap.cameras, len(snap.marks),
                   snap.options, snap.robots, snap.robot, snap.seed, snap.speed, snap.trace_point, snap.note,
                   self.recorder.active, panel.newest_news)
            if key == self._last_key and not force:
                return  # nothing new to show: an idle app sends nothing
            self._last_key = key
            self.recorder.frame()  # what is drawn now plays back after the time since the last frame
            if self.scene.follow(snap):  # a nudged camera, another scene: the views change with it
                panel.frames = self.scene.views.crops
            drawings = self.scene.views.drawings(snap, crosses=cameras.show_crosses.value, tripods=cameras.show_tripods.value)
            try:
                self.scene.update(snap, drawings)
                self.scene.show_caption(caption(snap) if self.recorder.active else None)
            except Exception as exc:  # the panel (status, Run/Pause) stays live and says what happened
                self.report("drawing the scene failed", exc)
            panel.update(snap, drawings)
            if (snap.robot, snap.workspace) != self._framed:  # another robot or scene: every view fits it
                if self._framed is not None:
                    self.pages.fit_all()
                self._framed = (snap.robot, snap.workspace)
            self.pushes += 1

    def report(self, what: str, exc: BaseException) -> None:
        """An error while drawing: one sentence in the page's status line, the traceback in the server
        log (once per distinct error, not at every frame)."""
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        text = bounded(first) if isinstance(exc, NotDrawn) else f"{what}: {type(exc).__name__}: {first}".rstrip(": ")
        if text != self.panel.error:  # once: the same error at every frame is no news
            self.panel.error = text
        if text != self._reported:
            self._reported = text
            print(f"vmc app: {text}", file=sys.stderr, flush=True)
            if not isinstance(exc, NotDrawn):  # a bug, not a state the scene declines to draw
                traceback.print_exception(exc, file=sys.stderr)

    def _push_loop(self) -> None:
        period = 1.0 / self.push_hz
        due = time.perf_counter()
        while not self._stop.is_set():
            try:
                self.push(force=False)
            except Exception as exc:  # never let one bad frame kill the display; say what happened
                self.report("drawing failed", exc)
            due = max(due + period, time.perf_counter())  # never try to catch up on missed frames
            self._stop.wait(due - time.perf_counter())

    def close(self) -> None:
        """Stop the push loop, the learner (thread and process) and the server; a recording to a file
        (`--record FILE`) is written."""
        self._stop.set()
        self._thread.join(timeout=5)
        stopped = self.recorder.stop() if self.recorder.path is not None else None
        if stopped is not None:
            recording, data, written = stopped
            print(f"vmc visualiser: recording of {recording.seconds:.0f} s ({len(data) / 1e6:.1f} MB) written to "
                  f"{written}", flush=True)
        self.session.close()
        self.server.stop()


LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")


def startup_warning(host: str, view_only: bool, maps_dir: str = "maps", token: str | None = None) -> str | None:
    """What a visitor can do when the page is open to the network with no control token and without
    --view-only; else None."""
    if host in LOCAL_HOSTS or view_only or token is not None:
        return None
    return (f"warning: --host {host} --no-token opens the page to the network and anyone who reaches it can "
            f"step, run, pause and reset the learner, change its schedules, robot, seed and options, extend the "
            f"segment, nudge camera 2, and save maps into (overwriting same-named ones) and load maps from "
            f"{maps_dir}/ by plain file name - nothing else on this machine. Leave out --no-token (a control token "
            f"then unlocks the controls) or pass --view-only to let visitors only watch.")


def token_lines(host: str, port: int, token: str) -> str:
    """What the start prints about the control token (as Jupyter prints its own): the token, where to
    enter it, and links that carry it (the page's websocket path; viser's ?websocket= parameter)."""
    names = ["localhost"] if host in LOCAL_HOSTS else [socket.gethostname(), "localhost"] if host in (
        "0.0.0.0", "::") else [host]
    links = "\n".join(f"    http://{name}:{port}/?websocket=ws://{name}:{port}{TOKEN_PATH}{token}" for name in names)
    return (f"control token: {token}\n"
            f"    enter it in the page's \"Control token\" field to take the controls, or open\n{links}\n"
            f"    every other tab watches.")


def caption(snap) -> str:
    """The scene's caption while recording: where the run is, so that a replay says it."""
    steps, _, once, _ = snap.history
    error = f" · error {error_text(once[-1])} after 1 correction" if len(steps) else ""
    return f"{snap.robot}, seed {snap.seed} · step {snap.t}{error}" + (" · last segment extended" if snap.extended else "")


def serve(host: str = "127.0.0.1", port: int = 8080, robot: str = "arm3", seed: int = 0, run: bool = False,
          robots: dict | None = None, maps_dir: str = "maps", view_only: bool = False, shadows: bool = True,
          speed: float | None = DEMO_SPEED, token: str | None = None, record: str | None = None) -> None:
    """Start the app and block until Ctrl-C, then shut down cleanly."""
    warning = startup_warning(host, view_only, maps_dir, token)
    if warning:
        print(warning, file=sys.stderr, flush=True)
    app = App(host=host, port=port, robot=robot, seed=seed, run=run, robots=robots, maps_dir=maps_dir,
              view_only=view_only, shadows=shadows, speed=speed, token=token, record=record)
    shown = "localhost" if host in ("127.0.0.1", "0.0.0.0") else host
    mode = "; view-only" if view_only else ("; a control token" if token else "")
    print(f"vmc visualiser: http://{shown}:{app.port}  ({robot}, seed {seed}{mode}; Ctrl-C quits)", flush=True)
    if token:
        print(token_lines(host, app.port, token), flush=True)
    if record:
        print(f"recording the scene into {record} (written when the app quits)", flush=True)
    signal.signal(signal.SIGTERM, _interrupt)  # `kill`, a service manager: shut down as for Ctrl-C
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        print("\nshutting down", flush=True)
    finally:
        app.close()  # a recording to a file is written here


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt
