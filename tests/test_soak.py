"""Soak test (slow): the app's learner thread at full speed for a long time, a client attached.

The real app (viser server, push loop, learner thread) runs with a websocket client that reads
everything the server sends. Under it the last segment is extended and restored again and
again, the schedules and the speed change, and a reach target is dragged about. At the end the
process's memory has grown by no more than a small bound, the client was fed all along, nothing
failed, and after the arm is restored the error returns to its converged value.

VMC_SOAK_SECONDS sets the length of the stress phase (default 45 s; longer soaks, e.g. 600, by hand).
"""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest
from helpers import wait_until


pytestmark = pytest.mark.slow

SOAK_SECONDS = float(os.environ.get("VMC_SOAK_SECONDS", "45"))
MEMORY_BOUND_MB = 40.0


def rss_mb(pid="self") -> float:
    try:
        with open(f"/proc/{pid}/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:  # no such process (yet)
        return 0.0


class Client:
    """A websocket client speaking viser's protocol version; counts what it receives."""

    def __init__(self, port: int):
        import viser
        from websockets.sync.client import connect

        self.ws = connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"],
                          max_size=None, open_timeout=10)
        self.messages = self.bytes = 0
        self.closed = threading.Event()
        # A browser announces itself with its camera; viser counts it as connected from then on.
        import msgspec

        from viser._messages import ViewerCameraMessage

        camera = ViewerCameraMessage(wxyz=(1.0, 0.0, 0.0, 0.0), position=(1.25, -1.05, 0.85), fov=1.0, near=0.01,
                                     far=100.0, image_height=720, image_width=1280, look_at=(0.3, 0.05, 0.12),
                                     up_direction=(0.0, 0.0, 1.0))
        self.ws.send(msgspec.msgpack.encode(camera.as_serializable_dict()))
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        try:
            for message in self.ws:
                self.messages += 1
                self.bytes += len(message)
        except Exception:
            pass
        self.closed.set()

    def close(self):
        self.ws.close()
        self.thread.join(timeout=5)




def converged_error(session, targets) -> float:
    """Mean error after one correction on fixed targets, learning paused."""
    from vmc import positioning_error

    session.pause()
    with session._lock:
        return float(positioning_error(session.learner, corrections=1, targets=targets)[0, 1])


def test_soak_app_at_full_speed_with_a_client(tmp_path):
    from app import App
    from app.commands.schedules import SCHEDULE_FIELDS
    from vmc import Schedules

    if not hasattr(os, "sysconf") or not os.path.exists("/proc/self/statm"):
        pytest.skip("needs /proc to measure memory")
    app = App(port=0, environment_map=False, push_hz=15.0)
    client = None
    try:
        client = Client(app.port)
        assert wait_until(lambda: len(app.server.get_clients()) == 1, 10), "the client did not connect"
        session = app.session
        targets = session.learner.config.workspace.sample(np.random.default_rng(123), 1000)

        # 1. Learn the book's 10 000 steps at full speed, the client watching.
        session.set_speed(None)
        session.run()
        assert wait_until(lambda: session.learner.t >= 10_000, 300), f"too slow: {session.learner.t} steps"
        before = converged_error(session, targets)
        assert before < 0.004, before  # converged (book arm, one correction: ~0.0015)

        # 2. Stress: extend/restore, schedules, speed, reach targets, all while running.
        session.run()
        rng = np.random.default_rng(0)
        rss, received = [], []
        started = time.monotonic()
        cycle = 0
        while time.monotonic() - started < SOAK_SECONDS:
            cycle += 1
            session.extend() if cycle % 2 else session.restore()
            if cycle % 3 == 0:
                session.set_schedules(sigma_out_final=float(rng.choice([0.05, 0.1])),
                                      eps_out_final=float(rng.choice([0.5, 0.4])))
            if cycle % 4 == 0:
                session.set_speed(float(rng.choice([500.0, 3000.0])) if cycle % 8 else None)
            if cycle % 5 == 0:
                session.set_reach_target(session.learner.config.workspace.sample(rng, 1)[0], learn=True)
            elif cycle % 5 == 1:
                session.set_reach_target(None)
            snap = session.snapshot()
            assert snap.running, f"learning stopped: {snap.message}"
            time.sleep(0.5)
            pid = session.trainer_pid  # the app's process and its learner process together
            rss.append(rss_mb() + (rss_mb(pid) if pid else 0.0))
            received.append(client.messages)
        assert cycle >= 20

        # 3. Memory: after the first quarter (caches, JIT-ed paths, buffers warmed up) it stays flat.
        warm = rss[len(rss) // 4]
        growth = max(rss[len(rss) // 4:]) - warm
        print(f"\nsoak: {cycle} cycles, {session.learner.t} steps, RSS {rss[0]:.0f} -> {rss[-1]:.0f} MB "
              f"(growth after warm-up {growth:.1f} MB), client got {client.messages} messages, "
              f"{client.bytes / 2**20:.0f} MB")
        assert growth < MEMORY_BOUND_MB, f"memory grew by {growth:.1f} MB"
        # The client was fed all along (frames kept coming in every stretch), and nothing failed.
        gaps = np.diff(received[::4])
        assert np.all(gaps > 0), received
        assert not client.closed.is_set()
        assert app.panel.error == "" or "drawing failed" not in app.panel.error

        # 4. Restored arm, book schedules: the error returns to its converged value.
        session.set_reach_target(None)
        session.restore()
        book = Schedules()
        session.set_schedules(t_max=book.eps.t_max, **{f"{name}_{end}": getattr(getattr(book, name), end)
                                                       for name in SCHEDULE_FIELDS for end in ("initial", "final")})
        assert session.learner.config.schedules == book
        session.set_speed(None)
        t0 = session.learner.t
        session.run()
        assert wait_until(lambda: session.learner.t >= t0 + 3000, 300)
        after = converged_error(session, targets)
        print(f"soak: error after one correction {before:.5f} before, {after:.5f} after")
        assert not session.learner.diverged.any()
        assert after < max(1.5 * before, before + 0.001), (before, after)
    finally:
        if client is not None:
            client.close()
        app.close()
