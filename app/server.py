"""The app: a viser server, the learner session, the scene, the panel, and one push loop.

The push loop is the only writer to the scene: it takes a snapshot of the session (a short
lock), builds both camera views, and sends them with the arm pose as one frame, at `push_hz`.
Training runs in the session's own thread, so drawing never throttles it; updates of the same
property are latest-wins in viser, so a slow browser drops frames instead of queueing them.
"""

from __future__ import annotations

import threading
import time

import viser

from .panel import Panel
from .scene import Scene
from .session import Session


class App:
    """A running visualiser. `App(port=0)` picks a free port: read `app.port`."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8080, robot: str = "arm3", seed: int = 0,
                 run: bool = False, push_hz: float = 10.0, environment_map: bool = True, verbose: bool = False):
        if not push_hz > 0:
            raise ValueError(f"push_hz must be > 0, got {push_hz}")
        self.session = Session(robot, seed)
        self.server = viser.ViserServer(host=host, port=port, label="vmc: visuomotor coordination", verbose=verbose)
        self.server.gui.configure_theme(control_width="large", show_share_button=False)
        if not environment_map:
            self.server.scene.configure_environment_map(None)
        self.server.initial_camera.position = (1.05, -0.85, 0.62)
        self.server.initial_camera.look_at = (0.32, 0.08, 0.1)
        self.server.initial_camera.up = (0.0, 0.0, 1.0)
        lrn = self.session.learner
        self.scene = Scene(self.server, lrn.world, lrn.config.lattice_shape, lrn.config.workspace)
        self.panel = Panel(self.server, self.session, self.scene.views.crops)
        self.push_hz = push_hz
        self.pushes = 0
        self._last_key = None
        self._stop = threading.Event()
        self._push_lock = threading.Lock()
        self.push()
        self._thread = threading.Thread(target=self._push_loop, name="vmc-push", daemon=True)
        self._thread.start()
        if run:
            self.session.run()

    @property
    def port(self) -> int:
        return self.server.get_port()

    def push(self, force: bool = True) -> None:
        """Draw the session's current state once (the loop calls this with force=False; tests may too)."""
        with self._push_lock:
            snap = self.session.snapshot()
            panel = self.panel
            key = (snap.t, snap.generation, snap.arm_version, snap.running, snap.message, panel.error,
                   panel.show_crosses.value, panel.show_tripods.value, snap.schedules,
                   None if snap.reach is None else tuple(snap.reach.target))
            if key == self._last_key and not force:
                return  # nothing new to show: an idle app sends nothing
            self._last_key = key
            drawings = self.scene.views.drawings(snap, crosses=panel.show_crosses.value, tripods=panel.show_tripods.value)
            self.scene.update(snap, drawings)
            panel.update(snap, drawings)
            self.pushes += 1

    def _push_loop(self) -> None:
        period = 1.0 / self.push_hz
        due = time.perf_counter()
        while not self._stop.is_set():
            try:
                self.push(force=False)
            except Exception as exc:  # never let one bad frame kill the display; say what happened
                self.panel.error = f"drawing failed: {type(exc).__name__}: {exc}"
            due = max(due + period, time.perf_counter())  # never try to catch up on missed frames
            self._stop.wait(due - time.perf_counter())

    def close(self) -> None:
        """Stop the push loop, the learner thread and the server."""
        self._stop.set()
        self._thread.join(timeout=5)
        self.session.close()
        self.server.stop()


def serve(host: str = "127.0.0.1", port: int = 8080, robot: str = "arm3", seed: int = 0, run: bool = False) -> None:
    """Start the app and block until Ctrl-C, then shut down cleanly."""
    app = App(host=host, port=port, robot=robot, seed=seed, run=run)
    shown = "localhost" if host in ("127.0.0.1", "0.0.0.0") else host
    print(f"vmc visualiser: http://{shown}:{app.port}  ({robot}, seed {seed}; Ctrl-C quits)", flush=True)
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        print("\nshutting down", flush=True)
    finally:
        app.close()
