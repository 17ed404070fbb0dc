"""The learner behind the app: one network, a learner process, a lock, and commands (what it
shows of them, `Snapshot`, `Reach` and `Options`, is in app/state.py).

`Session` is in parts, one file each. This file holds its state — the learner, the lock, the
snapshot, and the mirror of the learner process (`app/learner_link.py`) — and the session is
composed of its commands, by what they do (app/commands/): `run.py` (Run, Pause, Step, the
speed), `network.py` (Reset, Reproduce the book, the options of the next network),
`schedules.py`, `arm.py` (Extend and Restore segment), `cameras.py` (Nudge camera 2, Restore
cameras), `maps.py` (Save and Load map) and `reach.py` (a reach target, Trace the diagonal); and
of `app/learning.py`, the session's thread and the hooks of its training.

Every public method of `Session` is a command or a query that takes the lock briefly, so GUI
callbacks (from viser's thread pool, from any number of browser tabs, in any order) can call them
directly and never see a half-updated learner. `snapshot()` copies what the scene needs, for the
push loop to draw outside the lock.

While running, the training happens in a process of its own (`app/trainer.py`), so that drawing,
GUI callbacks and the WebSocket traffic never take the interpreter from it. `self.learner` is then
a mirror that the session's thread keeps up to date from the states the process publishes
(about 20 per second, and at every step the live plot evaluates); queries read the mirror. A
command that changes the learner first stops the process's run and takes its state back
(`_exclusive`), changes the learner here, and the run goes on from there: the learner is only
ever changed in one place at a time. Evaluations for the plot and the plan of the "Reproduce the
book" run (extend at 7000, stop at 10 000, at exactly those steps) are carried out here, on the
mirror. Without a learner process (`process=False`, or if it cannot start) the session's thread
trains in this process instead, in small batches under the lock.
"""

from __future__ import annotations

import collections
import contextlib
import sys
import threading
import time

import numpy as np

from vmc import Config, ConfigError, Learner, Schedules, WorkSpace
from vmc.world.cameras import BOOK_CAMERAS
from vmc.experiments.protocol import Driver, Plan, Throttle
from vmc.io.config_file import gallery_config
from vmc.io.maps import set_live_state
from vmc.world.gallery import available as gallery_available
from vmc.world.scene import horizontal_reach

from .commands.arm import ArmCommands
from .commands.cameras import CameraCommands
from .commands.maps import MapCommands
from .commands.network import NetworkCommands
from .commands.reach import ReachCommands
from .commands.run import DEMO_SPEED, RunCommands, check_speed
from .commands.schedules import ScheduleCommands
from .history import ErrorHistory
from .learner_link import LearnerLink
from .learning import Learning
from .state import ROBOTS, Options, Snapshot, describe_config

EVAL_PERIOD = 0.2  # s: at most this often an evaluation for the live plot while running fast


class Session(RunCommands, NetworkCommands, ScheduleCommands, ArmCommands, CameraCommands, MapCommands,
              ReachCommands, Learning):
    """One learner (robot, seed), trained in a process of its own while running; thread-safe commands.

    Its bases are its commands (app/commands/, a file per family) and its training
    (app/learning.py); the state they share, set up here, is the session's own."""

    def __init__(self, robot: str = "arm3", seed: int = 0, *, robots: dict[str, Config] | None = None,
                 eval_every: int = 100, eval_targets: int = 1000, batch_seconds: float = 0.01,
                 process: bool = True, speed: float | None = DEMO_SPEED):
        """`robots` adds choices to the bundled arms: name -> Config (arm, scene, lattice, schedules);
        `process=False` trains in this process (a thread) instead of a learner process; `speed`:
        learning steps per second while running (DEMO_SPEED, the book's 10 000 in about a minute, a
        pace a person can watch; None: as fast as it goes)."""
        if eval_every < 1 or eval_targets < 1:
            raise ValueError(f"eval_every and eval_targets must be >= 1, got {eval_every}, {eval_targets}")
        self.eval_every, self.eval_targets, self.batch_seconds = eval_every, eval_targets, batch_seconds
        self._lock = threading.RLock()
        self._link = LearnerLink(self._on_state, self._on_fallback, enabled=process)
        self._run_t = 0  # the mirror's step count when it last heard from the process
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._robots: dict[str, Config] = {name: Config(arm=name) for name in ROBOTS}
        self._robots.update(robots or {})
        # The gallery's arms (vmc.world.gallery, if installed): their auto scene is derived when first chosen.
        self._gallery = [r.name for r in gallery_available() if r.name not in self._robots]
        self._schedules = self._config(robot).schedules
        self._options = Options.of(self._config(robot))
        self._running = False
        self._speed: float | None = check_speed(speed)
        self._done = collections.deque()  # (time, steps taken in total) over the rate's window
        self._throttle = Throttle(EVAL_PERIOD)
        self._driver: Driver | None = None  # trains self.learner by its plan (vmc.experiments.protocol)
        self._total = 0
        self._generation = self._arm_version = 0
        # (message id, message, when): every message is news, a repeated one too; the message line
        # shows the newest of this, the reach feedback and the panel's own (app/panel.py)
        self._said = (0, "", time.monotonic())
        self._reach_at = 0.0  # when the reach target last changed
        self._note = ""  # why a run has not started yet, from the learner process
        self._previous = None  # (label, history arrays) of the network replaced last
        self._reach_of = (None, 0.0)  # (arm, its horizontal reach), see _arm_reach
        self._reach_target: np.ndarray | None = None
        self._trace = None  # (PathTrace, start time) while "Trace the diagonal" plays
        self._install(self._build(robot, seed), robot, seed)
        self._thread = threading.Thread(target=self._loop, name="vmc-session", daemon=True)
        self._thread.start()

    # --- building and replacing the learner ---------------------------------------------------

    @property
    def robots(self) -> tuple[str, ...]:
        return tuple(self._robots) + tuple(n for n in self._gallery if n not in self._robots)

    def _config(self, robot: str) -> Config:
        """The Config of a robot in the list (a gallery arm's is made, auto scene and all, when first asked)."""
        if robot not in self._robots and robot in self._gallery:
            self._robots[robot] = gallery_config(robot)
        if robot not in self._robots:
            raise ConfigError(f"unknown robot {robot!r}; choose one of {list(self.robots)}")
        return self._robots[robot]

    def _build(self, robot: str, seed: int, schedules: Schedules | None = None) -> Learner:
        schedules = self._schedules if schedules is None else schedules
        config = self._config(robot).replace(seeds=(seed,), schedules=schedules, **self._options.changes())
        return Learner(config)

    @property
    def message_id(self) -> int:
        """The number of the session's latest message (each message, a repeated one too, has its own)."""
        return self._said[0]

    @property
    def _message(self) -> str:
        """The message line's text from the session; assigning it says it anew (a new id)."""
        return self._said[1]

    @_message.setter
    def _message(self, text: str) -> None:
        self._said = (self._said[0] + 1, text, time.monotonic())

    def _install(self, learner: Learner, robot: str, seed: int) -> None:
        """Make `learner` current (lock held or during __init__); the curve of the network it
        replaces stays on the plot, faint, for comparison."""
        old = getattr(self, "history", None)
        if old is not None and len(old.arrays()[0]) >= 2:
            self._previous = (previous_label(self.robot, self.seed, self._network, describe_config(learner.config)),
                              old.arrays())
        self.learner, self.robot, self.seed = learner, robot, int(seed)
        self._network = describe_config(learner.config)
        self._book_scene = book_figure(robot, learner.config)
        self.history = ErrorHistory()
        # Alarms of fast re-learning (vmc.beyond.relearn) already in the network are not news.
        self._alarms_seen = 0 if learner.relearn is None else len(learner.relearn.alarms)
        self._generation += 1
        self._arm_version += 1
        self._trace = None
        self._follow_plan(Plan(eval_every=self.eval_every))
        self._driver.evaluate()

    def _follow_plan(self, plan: Plan) -> None:
        """Train the learner by `plan` from now on (lock held): the driver of vmc.experiments.protocol, with the
        session's hooks; the learner process gets the same plan with each run."""
        step_seconds = self._driver.step_seconds if self._driver is not None else 1e-3
        self._driver = Driver(self.learner, plan, evaluate=self._evaluate, on_event=self._on_event,
                              wants_evaluation=self._wants_evaluation, stop_on_divergence=True)
        self._driver.step_seconds = step_seconds  # measured cost of one learning step (sizes the batches)

    # --- queries ------------------------------------------------------------------------------

    @property
    def running(self) -> bool:
        return self._running

    def snapshot(self) -> Snapshot:
        with self._lock:
            lrn = self.learner
            reach = self._reach() if self._reach_target is not None else None
            pose = target = gross = final = winner = target_u = seen_gross = seen_final = None
            path = path_targets = trace_point = None
            trace = self._tracing()
            if trace is not None:
                (trace, i), path, path_targets, trace_point = trace, trace[0].positions, trace[0].targets, trace[1]
                pose, target, final, winner = trace.thetas[i], trace.targets[i], trace.positions[i], int(trace.winners[i])
                # (the images of network 0, the app's one, with learning off: World.look's measure)
                target_u, seen_final = lrn.world.look(target, 0, True), lrn.world.look(final, 0, True)
            elif reach is not None:
                pose, target, gross, final = reach.thetas[-1], reach.target, reach.positions[0], reach.positions[-1]
                winner, target_u, seen_gross, seen_final = reach.winner, reach.target_u, reach.seen[0], reach.seen[-1]
            elif lrn.last is not None:
                m = lrn.last
                pose, target, winner = m.theta_final[0].copy(), m.target[0].copy(), int(m.winner[0])
                gross, final = lrn.world.arm.forward(np.stack([m.theta_gross[0], m.theta_final[0]]))
                target_u, seen_gross, seen_final = m.u[0].copy(), m.v_gross[0].copy(), m.v_final[0].copy()
            world = lrn.world
            return Snapshot(
                t=lrn.t, generation=self._generation, arm_version=self._arm_version,
                robot=self.robot, seed=self.seed, arm=lrn.world.arm,
                w=lrn.w[0].copy(), theta=lrn.theta[0].copy(), A=lrn.A[0].copy(),
                pose=pose, target=target, gross=gross, final=final, winner=winner,
                target_u=target_u, seen_gross=seen_gross, seen_final=seen_final, reach=reach,
                history=self.history.arrays(), marks=tuple(self.history.marks),
                schedules=self._schedules, schedule_values=lrn.schedule_values(),
                running=self._running, speed=self._speed, rate=self._rate(),
                extended=lrn.extended, book=self._driver.plan.name == "book", message=self._message,
                message_id=self._said[0], message_at=self._said[2], reach_at=self._reach_at,
                trace_point=trace_point, note=self._note if self._running else "",
                reach_target=None if self._reach_target is None else self._reach_target.copy(),
                book_scene=self._book_scene, previous=self._previous, base_arm=world.base_arm,
                path=path, path_targets=path_targets,
                cameras=world.cameras, workspace=lrn.config.workspace, lattice_shape=tuple(lrn.config.lattice_shape),
                input_map=lrn.config.input_map, cameras_moved=bool(getattr(world, "cameras_moved", False)),
                robots=self.robots, options=self._options,
                network=self._network,
            )

    @property
    def _arm_reach(self) -> float:
        """The arm's horizontal reach from its base axis (vmc.world.scene), once per arm: the unit of
        the extension's share in the message line."""
        arm = self.learner.world.base_arm
        if self._reach_of[0] is not arm:
            self._reach_of = (arm, horizontal_reach(arm))
        return self._reach_of[1]

    @property
    def trainer_pid(self) -> int | None:
        """The learner process's id while there is one (for benchmarks and tests)."""
        return self._link.pid

    # --- the learner process ------------------------------------------------------------------

    @contextlib.contextmanager
    def _exclusive(self):
        """The lock, with the learner process's run (if any) stopped and its state taken back: for
        commands that change the learner. The session's thread starts a new run afterwards."""
        with self._lock:
            self._halt()
            try:
                yield
            finally:
                self._wake.set()

    def _halt(self) -> None:
        """Stop the run under way in the learner process and apply its last state (lock held)."""
        self._link.halt()

    def _start_run(self) -> None:
        """Hand the learner to the learner process and let it train (lock held)."""
        run = {"plan": self._driver.plan, "speed": self._speed, "batch_seconds": self.batch_seconds,
               "eval_targets": self.eval_targets, "throttle": self._throttled, "eval_seconds": EVAL_PERIOD}
        self._link.start_run(self.learner, self._generation, run)
        self._run_t = self.learner.t

    def _on_state(self, state, news: list, why: str) -> None:
        """Apply a state the learner process published, with its evaluations and changes (lock held)."""
        if why.startswith("note: "):  # not a state: why the run has not started yet
            self._note = why[len("note: "):]
            return
        self._note = ""
        if state is not None:
            set_live_state(self.learner, state)
        for item in news:
            if item[0] == "eval":
                self.history.add(*item[1:])
            else:  # ("event", t, kind): the plan changed the world there (or stopped)
                self._changed(item[2], item[1])
        steps, self._run_t = self.learner.t - self._run_t, self.learner.t
        if steps > 0:
            self._after_steps(steps)
        if why.startswith("error: "):
            self._stopped(why[len("error: "):])
            print(f"vmc app: {self._message}", file=sys.stderr, flush=True)  # the server log too
        elif why == "stop":
            self._driver.stopped = True
            self._stopped()

    def _on_fallback(self, reason: str) -> None:
        """No learner process from now on: the session's thread trains here (lock held)."""
        self._note = ""
        self._message = f"training in the app's own process ({reason})"

    # --- closing ------------------------------------------------------------------------------

    def close(self) -> None:
        with self._lock:
            self._halt()
            self._running = False
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=5)
        self._link.close()


def book_figure(robot: str, config: Config) -> str | None:
    """The book's figure of this network's set-up ("11.7" for the 3-joint arm, "11.9" for the 5-joint
    one), if it is the book's (a bundled arm in the book's scene, its lattice, ideal cameras); None
    otherwise: the book's error then measures something else, and the plot draws no book line."""
    if robot not in ROBOTS or str(config.arm) != robot:
        return None
    same = (config.workspace == WorkSpace() and config.cameras == BOOK_CAMERAS
            and tuple(config.lattice_shape) == (7, 12, 4) and config.input_map == "lattice" and not config.sensors)
    return {"arm3": "11.7", "arm5": "11.9"}[robot] if same else None


def previous_label(robot: str, seed: int, network: str, now: str) -> str:
    """The legend's name of the network replaced: its robot and seed, and the choices in which it
    differs from the new one (Beyond's options)."""
    differ = [part for part in network.split(", ") if part not in now.split(", ")]
    return f"before: {robot}, seed {seed}" + "".join(f", {part}" for part in differ)
