"""A storm of commands from several websocket clients: the app's memory before, at its peak and after,
and how long a Step takes to show once the storm ends (the backlog).

Each client is a real websocket connection speaking viser's wire format (not a browser) that sends,
as fast as the server takes them, clicks of Step, values of the σ slider and of "Move dx, dy, dz",
and a few hostile values (which the guard refuses). The app runs in this process (its learner in
a process of its own); memory is this process's resident set (the clients add a few MB).

    python benchmarks/storm_app.py [--clients 4] [--seconds 60] [--rate 0] [--settle 10]

With --rate 0 each client floods and is disconnected by the guard within a second (app/guard.py,
FLOOD); with a rate below that (e.g. --rate 400) the storm goes on for the whole time and the
guard's latest-wins throttle keeps the work to 50 applications a second per client and element.

Numbers measured on a busy shared machine vary; re-measure on a quiet one before quoting them.
"""

from __future__ import annotations

import argparse
import random
import socket
import threading
import time

import msgspec
import viser
from websockets.sync.client import connect

from app.server import App


CAMERA = {"type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0], "position": [1.0, -0.8, 0.6], "fov": 0.9,
          "near": 0.01, "far": 100.0, "image_height": 850, "image_width": 1400, "look_at": [0.3, 0.0, 0.1],
          "up_direction": [0.0, 0.0, 1.0]}  # what a browser sends first: viser counts a client from it


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def storm(port: int, uuids: dict, stop: threading.Event, counts: list, index: int, sockets: list,
          rate: float) -> None:
    ws = connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"], max_size=None,
                 compression=None)
    sockets.append(ws)
    threading.Thread(target=lambda: _drain(ws), daemon=True).start()
    ws.send(msgspec.msgpack.encode(CAMERA))
    rng = random.Random(index)
    values = [("step", True), ("sigma", lambda: round(rng.uniform(0.5, 5.0), 2)),
              ("move", lambda: [rng.uniform(-0.01, 0.01), 0.0, 0.0]), ("move", [1, 2, 3, 4]), ("sigma", "x")]
    sent = 0
    try:
        while not stop.is_set():
            name, value = rng.choice(values)
            value = value() if callable(value) else value
            ws.send(msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": uuids[name],
                                            "updates": {"value": value}}))
            sent += 1
            counts[index] = sent
            if rate:
                time.sleep(1.0 / rate)
    except Exception:  # the socket shut at the storm's end while a send waited for the server
        pass


def _drain(ws) -> None:
    try:
        while True:
            ws.recv()
    except Exception:
        pass


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", type=int, default=4)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--rate", type=float, default=0.0,
                        help="messages a second per client (default 0: as fast as the server takes them)")
    parser.add_argument("--settle", type=float, default=10.0, help="seconds after the storm before 'after'")
    args = parser.parse_args()
    app = App(port=0, environment_map=False)
    try:
        panel = app.panel
        uuids = {"step": panel.learn.step_button._impl.uuid,
                 "sigma": panel.schedules.schedule_inputs["sigma_initial"]._impl.uuid,
                 "move": panel.cameras.nudge_shift._impl.uuid}
        time.sleep(3)
        before = rss_mb()
        print(f"idle: {before:.0f} MB; storm of {args.clients} clients for {args.seconds:g} s", flush=True)
        stop, counts, sockets = threading.Event(), [0] * args.clients, []
        threads = [threading.Thread(target=storm, args=(app.port, uuids, stop, counts, i, sockets, args.rate), daemon=True)
                   for i in range(args.clients)]
        for t in threads:
            t.start()
        peak, started = before, time.perf_counter()
        while time.perf_counter() - started < args.seconds:
            peak = max(peak, rss_mb())
            time.sleep(0.2)
        stop.set()
        for ws in sockets:  # a client blocked in send (the server reads slower than it sends) stops too
            try:
                ws.socket.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        for t in threads:
            t.join(5)
        ended = time.perf_counter()
        print(f"storm over: {sum(counts)} messages sent", flush=True)
        # The backlog: one more Step from a fresh client; how long until the step count moves?
        probe = connect(f"ws://127.0.0.1:{app.port}", subprotocols=[f"viser-v{viser.__version__}"], max_size=None,
                        open_timeout=300)
        threading.Thread(target=lambda: _drain(probe), daemon=True).start()
        probe.send(msgspec.msgpack.encode(CAMERA))
        time.sleep(0.5)
        t0 = app.session.snapshot().t
        probe.send(msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": uuids["step"],
                                           "updates": {"value": True}}))
        while app.session.snapshot().t == t0 and time.perf_counter() - ended < 60:
            peak = max(peak, rss_mb())
            time.sleep(0.01)
        backlog = time.perf_counter() - ended
        probe.close()
        time.sleep(args.settle)
        after = rss_mb()
        print(f"{args.clients} clients x {args.seconds:g} s: {sum(counts)} messages sent, "
              f"{app.guard.refused} refused, {app.guard.accepted} accepted, {app.guard.dropped} dropped (latest wins), "
              f"{app.guard.disconnected} clients disconnected for flooding; steps taken {app.session.snapshot().t}")
        print(f"memory (RSS of the app's process): before {before:.0f} MB, peak {peak:.0f} MB, "
              f"after {after:.0f} MB ({args.settle:g} s later)")
        print(f"a Step after the storm showed {backlog:.2f} s after it ended")
    finally:
        app.close()


if __name__ == "__main__":
    main()
