"""The session's line to the learner process (`app/trainer.py`): start it, hand it runs, follow them.

`LearnerLink` owns the process handle and the numbering of runs. The session calls it with its own
lock held (except `start`, which takes about a second); what the process sends back reaches the
session through two callbacks given at construction:

    on_state(state, news, why)   a state published by the run under way (vmc.io.maps.live_state,
                                 or None), what happened since the last (evaluations, changes: see
                                 app/trainer.py), and why it was sent: "tick", "stop", "paused", "error: ...",
                                 or "note: ..." (no state: why the run has not started yet)
    on_fallback(reason)    no learner process from now on: the session trains in its own

A run's messages after it has ended (a newer run, a new network) are dropped here.
"""

from __future__ import annotations

import threading
import time
from typing import Callable

from vmc.io.maps import live_state, map_bytes


class LearnerLink:
    """One learner process for one session, started on first use; `enabled` until it fails."""

    def __init__(self, on_state: Callable[[dict | None, list, str], None], on_fallback: Callable[[str], None],
                 enabled: bool = True):
        self._on_state, self._on_fallback = on_state, on_fallback
        self.enabled = bool(enabled)
        self._rx = threading.Lock()  # one reader of the process's pipe at a time
        self._trainer = None  # app.trainer.Trainer, started at the first run
        self._epoch = 0  # numbers the runs handed to the process
        self._active: int | None = None  # the run under way there, if any
        self.generation = None  # the network the process holds

    @property
    def pid(self) -> int | None:
        """The learner process's id while there is one (for benchmarks and tests)."""
        return None if self._trainer is None or not self.enabled else self._trainer.pid

    @property
    def process(self):
        """The learner process's subprocess.Popen while there is one."""
        return None if self._trainer is None else self._trainer.process

    @property
    def running(self) -> bool:
        """A run is under way in the process."""
        return self._active is not None

    @property
    def started(self) -> bool:
        return self._trainer is not None

    def start(self, lock, still_wanted: Callable[[], bool]) -> None:
        """Start the learner process (call outside `lock`: it takes about a second)."""
        from .trainer import Trainer

        try:
            trainer = Trainer()
        except Exception as exc:  # no processes here: train in this one
            with lock:
                self.fallback(f"no learner process: {type(exc).__name__}: {exc}".splitlines()[0])
            return
        with lock:
            if self._trainer is None and self.enabled and still_wanted():
                self._trainer, trainer = trainer, None
        if trainer is not None:
            trainer.close()

    def start_run(self, learner, generation: int, plan: dict) -> None:
        """Hand `learner` to the process and let it train by `plan` (session lock held)."""
        try:
            if self.generation != generation:
                self._trainer.send("load", generation, map_bytes(learner, allow_diverged=True))
                self.generation = generation
            self._epoch += 1
            self._trainer.send("run", self._epoch, live_state(learner), plan)
        except Exception as exc:  # no process here (or a state it cannot take): train in this one
            self.fallback(f"{type(exc).__name__}: {exc}".splitlines()[0])
            return
        self._active = self._epoch

    def halt(self) -> None:
        """Stop the run under way and apply its last state (session lock held)."""
        if self._active is None or self._trainer is None:
            return
        with self._rx:
            self._trainer.send("pause", self._active)
            deadline = time.monotonic() + 30.0
            while self._active is not None:
                msg = self._trainer.receive(min(1.0, max(0.0, deadline - time.monotonic())))
                if msg is not None:
                    self._on_message(msg)
                elif not self._trainer.alive() or time.monotonic() > deadline:
                    self.fallback("the learner process stopped answering")

    def follow(self, lock, timeout: float = 0.02) -> None:
        """Wait up to `timeout` for the run's next message and apply it (call outside `lock`)."""
        with lock:
            trainer = self._trainer if self._active is not None else None
        if trainer is None:
            return
        with self._rx:
            msg = trainer.receive(timeout)
        if msg is not None:
            with lock:
                if trainer is self._trainer:
                    self._on_message(msg)
        elif not trainer.alive():
            with lock:
                if trainer is self._trainer:
                    self.fallback("the learner process ended")

    def _on_message(self, msg) -> None:
        kind = msg[0]
        if kind == "failed":
            self.fallback(f"it could not take the network: {msg[2]}")
            return
        if kind != "state" or msg[1] != self._active:
            return  # "loaded", or a state of a run that has ended since
        _, _, state, news, why = msg
        if why != "tick" and not why.startswith("note: "):  # a note comes before the run's first states
            self._active = None
        self._on_state(state, news, why)

    def fallback(self, reason: str) -> None:
        """No learner process from now on (session lock held)."""
        self.enabled, self._active = False, None
        trainer, self._trainer = self._trainer, None
        self._on_fallback(reason)
        if trainer is not None:
            threading.Thread(target=trainer.close, daemon=True).start()

    def close(self) -> None:
        trainer, self._trainer = self._trainer, None
        if trainer is not None:
            trainer.close()
