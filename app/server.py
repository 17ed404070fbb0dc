"""The app: a viser server, the learner session, the scene, the panel, and one push loop.

The push loop is the only writer to the scene: it takes a snapshot of the session (a short
lock), builds both camera views, and sends them with the arm pose as one frame, at `push_hz`.
Training runs in the session's learner process (`trainer.py`), so drawing never throttles it;
updates of the same property are latest-wins in viser, so a slow browser drops frames instead of
queueing them.
"""

from __future__ import annotations

import sys
import threading
import time
import traceback

import viser

from .guard import MessageGuard, bounded
from . import connection_log, outgoing
from .panel import Panel
from .scene import NotDrawn, Scene, framing
from .session import Session


class App:
    """A running visualiser. `App(port=0)` picks a free port: read `app.port`."""

    # Should the session train in this process (no learner process could start), its thread and
    # the push loop share one interpreter: hand the GIL over less often (every 20 ms, not 5) so
    # that training runs in longer stretches; drawing at 10 Hz and GUI callbacks do not notice.
    SWITCH_INTERVAL = 0.02

    def __init__(self, host: str = "127.0.0.1", port: int = 8080, robot: str = "arm3", seed: int = 0,
                 run: bool = False, push_hz: float = 10.0, environment_map: bool = True, verbose: bool = False,
                 robots: dict | None = None, maps_dir: str = "maps", view_only: bool = False, shadows: bool = True):
        """`robots`: extra robot choices, name -> vmc.Config (a custom URDF); `maps_dir`: the only
        folder Save and Load touch; `view_only`: every control disabled and refused server-side;
        `shadows`: start with shadows in the 3-D scene (a checkbox in the panel turns them off)."""
        if not push_hz > 0:
            raise ValueError(f"push_hz must be > 0, got {push_hz}")
        sys.setswitchinterval(self.SWITCH_INTERVAL)
        self.session = Session(robot, seed, robots=robots)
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
        self._frame_view(self.server.initial_camera, aspect=1.2)
        self.ready_clients: set[int] = set()  # pages whose loading notice has gone
        self.server.on_client_connect(self._greet)
        self.panel = Panel(self.server, self.session, self.scene.views.crops, maps_dir=maps_dir, view_only=view_only,
                           shadows=shadows)
        self.guard = MessageGuard(self.server, self._refused_input)  # every client's value checked first
        self.push_hz = push_hz
        self.pushes = 0
        self._last_key = None
        self._reported = None  # the last drawing error written to the log
        self._stop = threading.Event()
        self._push_lock = threading.Lock()
        self.push()
        self._thread = threading.Thread(target=self._push_loop, name="vmc-push", daemon=True)
        self._thread.start()
        if run:
            self.session.run()

    def _refused_input(self, line: str) -> None:
        self.panel.error = bounded(line)

    def _frame_view(self, camera, aspect: float) -> None:
        """Point a camera (the initial one, or a client's) at the whole scene for a window of `aspect`."""
        eye, centre = framing(*self.scene.bounds(), aspect=aspect, fov=camera.fov)
        camera.up = (0.0, 0.0, 1.0)
        camera.position, camera.look_at = tuple(eye), tuple(centre)

    def _greet(self, client) -> None:
        """A new page: a loading notice until it answers, and the whole scene framed for its window."""
        notice = client.add_notification("Loading the 3-D scene…", "The page may not answer clicks until this "
                                         "note goes.", loading=True, with_close_button=False)
        threading.Thread(target=self._when_ready, args=(client, notice), daemon=True).start()

    def _when_ready(self, client, notice, timeout: float = 60.0) -> None:
        """Wait for the page's first camera report (sent once its 3-D view is up), frame the scene
        for that window's shape, then wait for the page to report the framed view back: a page
        still busy loading (software WebGL, the environment map) answers only when it is done.
        Then take the loading notice away."""
        def report() -> float:
            try:
                return client.camera.update_timestamp if client.camera.image_height > 0 else 0.0
            except AssertionError:  # viser: no camera report yet
                return 0.0

        end = time.monotonic() + timeout

        def wait(condition) -> bool:
            while time.monotonic() < end and not self._stop.is_set():
                if condition():
                    return True
                time.sleep(0.05)
            return False

        try:
            if wait(lambda: report() > 0):
                self._frame_view(client.camera, client.camera.aspect)
                sent = time.time()
                wait(lambda: report() > sent)
            self.ready_clients.add(client.client_id)
            notice.remove()
        except Exception:  # the page has gone meanwhile
            pass

    @property
    def port(self) -> int:
        return self.server.get_port()

    def push(self, force: bool = True) -> None:
        """Draw the session's current state once (the loop calls this with force=False; tests may too)."""
        with self._push_lock:
            snap = self.session.snapshot()
            panel, cameras = self.panel, self.panel.cameras
            key = (snap.t, snap.generation, snap.arm_version, snap.running, snap.message, panel.error,
                   cameras.show_crosses.value, cameras.show_tripods.value, snap.schedules,
                   None if snap.reach is None else tuple(snap.reach.target), snap.cameras, len(snap.marks),
                   snap.options, snap.robots, snap.robot, snap.seed, snap.speed)
            if key == self._last_key and not force:
                return  # nothing new to show: an idle app sends nothing
            self._last_key = key
            if self.scene.follow(snap):  # a nudged camera, another scene: the views change with it
                panel.frames = self.scene.views.crops
            drawings = self.scene.views.drawings(snap, crosses=cameras.show_crosses.value, tripods=cameras.show_tripods.value)
            try:
                self.scene.update(snap, drawings)
            except Exception as exc:  # the panel (status, Run/Pause) stays live and says what happened
                self.report("drawing the scene failed", exc)
            panel.update(snap, drawings)
            self.pushes += 1

    def report(self, what: str, exc: BaseException) -> None:
        """An error while drawing: one sentence in the page's status line, the traceback in the server
        log (once per distinct error, not at every frame)."""
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        text = bounded(first) if isinstance(exc, NotDrawn) else f"{what}: {type(exc).__name__}: {first}".rstrip(": ")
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
        """Stop the push loop, the learner (thread and process) and the server."""
        self._stop.set()
        self._thread.join(timeout=5)
        self.session.close()
        self.server.stop()


LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")


def startup_warning(host: str, view_only: bool, maps_dir: str = "maps") -> str | None:
    """What a visitor can do when the page is open to the network without --view-only; else None."""
    if host in LOCAL_HOSTS or view_only:
        return None
    return (f"warning: --host {host} opens the page to the network and anyone who reaches it can "
            f"step, run, pause and reset the learner, change its schedules, robot, seed and options, extend the "
            f"segment, nudge camera 2, and save maps into (overwriting same-named ones) and load maps from "
            f"{maps_dir}/ by plain file name - nothing else on this machine. Pass --view-only to let visitors "
            f"only watch.")


def serve(host: str = "127.0.0.1", port: int = 8080, robot: str = "arm3", seed: int = 0, run: bool = False,
          robots: dict | None = None, maps_dir: str = "maps", view_only: bool = False, shadows: bool = True) -> None:
    """Start the app and block until Ctrl-C, then shut down cleanly."""
    warning = startup_warning(host, view_only, maps_dir)
    if warning:
        print(warning, file=sys.stderr, flush=True)
    app = App(host=host, port=port, robot=robot, seed=seed, run=run, robots=robots, maps_dir=maps_dir,
              view_only=view_only, shadows=shadows)
    shown = "localhost" if host in ("127.0.0.1", "0.0.0.0") else host
    mode = "; view-only" if view_only else ""
    print(f"vmc visualiser: http://{shown}:{app.port}  ({robot}, seed {seed}{mode}; Ctrl-C quits)", flush=True)
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        print("\nshutting down", flush=True)
    finally:
        app.close()
