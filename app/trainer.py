"""The learner's own process: training at full speed, away from the interpreter that draws.

In one process the learner thread and the push loop, the GUI callbacks and viser's event loop
share one interpreter lock, so every millisecond spent drawing is a millisecond not learning. Here
the training runs in a child process with its own interpreter, on its own core where there is one.

The session (`app/session.py`) keeps the authoritative copy of the learner whenever training is
not running, and a mirror of it while it runs; this process only ever trains. It is started as
`python -m app.trainer FD` and talks over one socket (a `multiprocessing.connection.Connection`,
every message a pickled tuple; both ends are this app, nothing else can connect):

    session -> trainer
      ("load", generation, map bytes)      a new network (Reset, Load, robot, seed): rebuild it
      ("run", epoch, state, run)           continue from `state` (vmc.io.maps.live_state)
      ("pause", epoch)                     stop and answer with the state
      ("quit",)
    trainer -> session
      ("state", epoch, state, news, why)   published while running: why is "tick", "stop" (the
                                           plan ended or stopped), "paused", "error: <one
                                           line>" (training stopped itself) or "note: <one line>"
                                           (state None: why the first steps take a while); news lists what
                                           happened since the last: ("eval", t, gross, 1 correction, 2 corrections)
                                           and ("event", t, kind)
      ("ready",)                           once, when its imports are done
      ("loaded", generation) / ("failed", generation, message)

`run` holds the plan (vmc.experiments.protocol.Plan: the "Reproduce the book" events, a stop), the speed
(steps/s or None), the batch length in seconds, how many targets an evaluation draws, whether
evaluations are throttled (running as fast as it goes: at most every `eval_seconds`, and every
1000 steps), and how often to publish. The evaluations for the plot are made here, on the
learner's own evaluation generators, and travel with the state; so do the plan's changes.
"""

from __future__ import annotations

import math
import os
import socket
import subprocess
import sys
import time
import traceback
from multiprocessing.connection import Connection

PUBLISH_SECONDS = 0.05  # the display's state at least this often (the push loop draws at ~10 Hz)


def serve(conn) -> None:
    """The child process's main loop: load networks, train them on request, publish their state."""
    try:
        _serve(conn)
    except (EOFError, OSError, KeyboardInterrupt):  # the app has gone: so does this process
        pass


def _serve(conn) -> None:
    from vmc.model.learner import compiled_kernel
    from vmc.io.maps import live_state, load_learner, set_live_state

    compiled_kernel()  # numba's import (about a second) before "ready", not in the first step
    conn.send(("ready",))
    learner, generation = None, None
    pending = None  # a message that arrived while training and ends the run
    timing = {"step_seconds": 1e-3}  # measured cost of one step, sizes the batches
    while True:
        msg = pending if pending is not None else conn.recv()
        pending = None
        kind = msg[0]
        if kind == "quit":
            return
        if kind == "load":
            _, gen, data = msg
            try:
                learner, generation = load_learner(f"network {gen}", data, allow_nonfinite=True), gen
                conn.send(("loaded", gen))
            except Exception as exc:  # say what went wrong; the session falls back to training itself
                learner, generation = None, None
                conn.send(("failed", gen, f"{type(exc).__name__}: {exc}".splitlines()[0]))
            continue
        if kind == "pause":  # not running: answer at once
            conn.send(("state", msg[1], None if learner is None else live_state(learner), [], "paused"))
            continue
        if kind != "run":
            continue
        _, epoch, state, run = msg
        if learner is None:
            conn.send(("state", epoch, None, [], "error: the learner process has no network (its load failed)"))
            continue
        set_live_state(learner, state)
        pending = _train(conn, learner, epoch, run, live_state, timing)


def _train(conn, learner, epoch: int, run: dict, live_state, timing: dict):
    """Train by the run's plan until paused, its end or stop, or an error; return the message
    that ended it (or None). The training itself is vmc.experiments.protocol.Driver's."""
    from vmc.experiments.protocol import Driver, Throttle

    speed, batch_seconds = run["speed"], run["batch_seconds"]
    publish_seconds = run.get("publish_seconds", PUBLISH_SECONDS)
    news = []  # evaluations and changes since the last state sent
    last_publish = time.perf_counter()

    def publish(why: str) -> None:
        nonlocal last_publish
        conn.send(("state", epoch, live_state(learner), list(news), why))
        news.clear()
        last_publish = time.perf_counter()

    def evaluate(lrn) -> None:
        point = evaluation(lrn, run["eval_targets"])
        problem = not_finite(lrn, point)
        if problem:  # a diverged learner's figures are no figures: the run stops and says so
            driver.error, driver.stopped = problem, True
            return
        news.append(("eval",) + point)
        publish("tick")

    note = preparing(learner)
    if note:  # before the first batch, which waits for it
        conn.send(("state", epoch, None, [], f"note: {note}"))
    driver = Driver(learner, run["plan"], evaluate=evaluate, stop_on_divergence=True,
                    on_event=lambda event: news.append(("event", learner.t, event.kind)),
                    wants_evaluation=Throttle(run["eval_seconds"]) if run["throttle"] else None)
    driver.step_seconds = timing["step_seconds"]
    while True:
        batch = driver.batch(batch_seconds) if speed is None else max(1, int(round(speed * 0.05)))
        started = time.perf_counter()
        try:
            driver.train(batch)
        except Exception as exc:  # a bug: report it in one line rather than hang the session
            publish(f"error: {type(exc).__name__}: {exc}".splitlines()[0])
            traceback.print_exc()
            return None
        timing["step_seconds"] = driver.step_seconds
        if driver.error is not None:
            publish(f"error: {driver.error}")
            return None
        if driver.stopped:
            publish("stop")
            return None
        if time.perf_counter() - last_publish >= publish_seconds:
            publish("tick")
        # Between batches: a pause (or any other message) ends the run; pace a limited speed.
        wait = 0.0 if speed is None else max(0.0, batch / speed - (time.perf_counter() - started))
        if conn.poll(wait):
            msg = conn.recv()
            publish("paused")  # a pause, or anything else while running: stop, say where, then handle it
            return None if msg[0] == "pause" else msg


def evaluation(learner, n_targets: int) -> tuple[int, float, float, float]:
    """(step, error after the gross move, after 1 and after 2 corrections) of network 0, on
    `n_targets` fresh targets from its own evaluation generator: a point of the app's error plot.
    (The book's ≈ 0.0004 is an error after two corrections, docs/model.md §5.)"""
    from vmc import positioning_error

    err = positioning_error(learner, n_targets, corrections=2)[0]
    return learner.t, float(err[0]), float(err[1]), float(err[2])


def not_finite(learner, point) -> str | None:
    """The divergence line for an evaluation (step, errors...) that is NaN or infinite, else None."""
    step, gross, corrected = point[:3]
    if all(math.isfinite(x) for x in point[1:]):
        return None
    return (f"learning diverged (seed {learner.config.seeds[0]} at step {step}): the positioning error is not "
            f"finite ({gross:g} after the gross move, {corrected:g} after 1 correction)")


def preparing(learner) -> str | None:
    """Why the first steps of `learner` will take a while in this process, or None: numba has not yet
    loaded (or, the first time on a machine, compiled) the rule for its number of joints — the
    5-joint arm's rule with its learned null space is a function of its own, compiled on its first
    use (about 5 s here), the 3-joint one about 15 s into an empty cache."""
    from vmc.model.learner import compiled_kernel

    kernel = compiled_kernel()
    if kernel is None or learner.kernel_reason is not None:
        return None
    rule = kernel.learn_redundant if learner.redundancy is not None else kernel.learn
    if rule.signatures:
        return None
    return f"numba compiles the {learner.L}-joint rule: once per machine, up to half a minute"


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of process `pid` so far (from /proc; 0 if it is gone): for the
    benchmark and tests, which measure what the learner process and the browser use."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class Trainer:
    """The session's handle on the learner process (started on first use, one per session)."""

    def __init__(self, timeout: float = 60.0):
        """Start the process and wait until it is ready (about a second: it imports NumPy and vmc);
        RuntimeError if it does not come up within `timeout` seconds.

        The process runs this file with a fresh interpreter (never a fork of this one, whose
        threads would be copied mid-step, and never a re-run of the caller's main script, as
        multiprocessing's "spawn" does), talking over a socket pair.
        """
        ours, theirs = socket.socketpair()
        try:
            self.process = subprocess.Popen([sys.executable, "-m", "app.trainer", str(theirs.fileno())],
                                            pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL)
        finally:
            theirs.close()
        self.conn = Connection(ours.detach())
        self.generation = None  # the network the process holds
        if self.receive(timeout) != ("ready",):
            self.close()
            raise RuntimeError(f"the learner process did not start within {timeout:g} s")

    @property
    def pid(self) -> int:
        return self.process.pid

    def alive(self) -> bool:
        return self.process.poll() is None

    def send(self, *msg) -> None:
        self.conn.send(msg)

    def receive(self, timeout: float):
        """The next message, or None after `timeout` seconds; None too if the process is gone."""
        try:
            if self.conn.poll(timeout):
                return self.conn.recv()
        except (EOFError, OSError):
            return None
        return None

    def close(self) -> None:
        try:
            self.conn.send(("quit",))
        except (OSError, ValueError):
            pass
        try:
            self.process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(timeout=5)
        self.conn.close()


if __name__ == "__main__":  # the learner process: python -m app.trainer FD
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is for the app, which then says "quit"
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices: BLAS threads only cost here
    serve(Connection(int(sys.argv[1])))
