"""The learner behind the app: one network, a learner process, a lock, and commands (what it
shows of them, `Snapshot`, `Reach` and `Options`, is in app/state.py).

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
import dataclasses
import math
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

from vmc import Config, ConfigError, Learner, Schedules
from vmc.io.config_file import gallery_config
from vmc.world.gallery import available as gallery_available
from vmc.experiments.paths import smoothness, trace_diagonal
from vmc.io.maps import MapFileError, load_learner, map_networks, save_learner, set_live_state
from vmc.experiments.protocol import Driver, Event, Plan, Throttle
from vmc.core.schedules import SCHEDULE_NAMES as SCHEDULE_FIELDS

from .guard import bounded
from .history import ErrorHistory
from .learner_link import LearnerLink
from .state import ROBOTS, Options, Reach, Snapshot, describe_config
from .trainer import evaluation, not_finite

SEED_MAX = 2**32 - 1
RATE_SECONDS = 1.5  # the steps/s readout averages over this long
EVAL_PERIOD = 0.2  # s: at most this often an evaluation for the live plot while running fast
TRACE_SECONDS, TRACE_HOLD = 5.0, 3.0  # "Trace the diagonal": play the path, then hold its end


class Session:
    """One learner (robot, seed), trained in a process of its own while running; thread-safe commands."""

    def __init__(self, robot: str = "arm3", seed: int = 0, *, robots: dict[str, Config] | None = None,
                 eval_every: int = 100, eval_targets: int = 1000, batch_seconds: float = 0.01,
                 process: bool = True):
        """`robots` adds choices to the bundled arms: name -> Config (arm, scene, lattice, schedules);
        `process=False` trains in this process (a thread) instead of a learner process."""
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
        self._speed: float | None = None
        self._done = collections.deque()  # (time, steps taken in total) over the rate's window
        self._throttle = Throttle(EVAL_PERIOD)
        self._driver: Driver | None = None  # trains self.learner by its plan (vmc.experiments.protocol)
        self._total = 0
        self._generation = self._arm_version = 0
        self._message = ""
        self._reach_target: np.ndarray | None = None
        self._trace = None  # (PathTrace, start time) while "Trace the diagonal" plays
        self._install(self._build(robot, seed), robot, seed)
        self._thread = threading.Thread(target=self._loop, name="vmc-session", daemon=True)
        self._thread.start()

    # --- building and replacing the learner -----------------------------------------------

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

    def _install(self, learner: Learner, robot: str, seed: int) -> None:
        """Make `learner` current (lock held or during __init__)."""
        self.learner, self.robot, self.seed = learner, robot, int(seed)
        self._network = describe_config(learner.config)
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

    def reset(self, robot: str | None = None, seed: int | None = None) -> None:
        """A new network for (robot, seed), t = 0, the current schedules; keeps running if it was."""
        robot = self.robot if robot is None else robot
        seed = self.seed if seed is None else seed
        seed = check_seed(seed)
        learner = self._build(robot, seed)  # slow part, outside the lock
        with self._exclusive():
            self._install(learner, robot, int(seed))
            self._message = f"new network: {robot}, seed {int(seed)}"

    # --- commands ---------------------------------------------------------------------------

    def step(self, n: int = 1) -> None:
        """Take n learning steps now (the Step button)."""
        with self._exclusive():
            self._learn(int(n), resume=True)

    def run(self) -> None:
        with self._lock:
            if not self._running:
                self._done.clear()  # the rate of this run, not one averaged over the pause before it
            self._driver.resume()  # past a stop of the plan (a book run goes on where it was)
            self._run_to_t_max()
            self._running = True
            self._message = ""
        self._wake.set()

    def _run_to_t_max(self) -> None:
        """Run trains to t_max and pauses there; from t_max on it goes on until Pause (lock held)."""
        t_max = self._schedules.end_step
        plan = self._driver.plan.stopping_at(t_max if self.learner.t < t_max else None)
        if plan != self._driver.plan:
            self._follow_plan(plan)

    def pause(self) -> None:
        with self._exclusive():
            self._running = False  # a book run resumes where it was on the next Run

    @property
    def running(self) -> bool:
        return self._running

    def set_speed(self, steps_per_second: float | None) -> None:
        """Learning steps per second while running; None (or inf) = as fast as it goes."""
        if steps_per_second is not None and not steps_per_second > 0:
            raise ValueError(f"speed must be > 0 steps/s, got {steps_per_second}")
        with self._exclusive():
            self._speed = None if steps_per_second in (None, float("inf")) else float(steps_per_second)

    def extend(self) -> None:
        with self._exclusive():
            self.learner.extend_last_segment()
            self._arm_changed("extend")

    def restore(self) -> None:
        with self._exclusive():
            self.learner.restore_segment()
            self._arm_changed("restore")

    def set_options(self, **changes) -> Options:
        """Change the options for the next network (sensor=..., pixels=..., noise_px=..., relearn=...,
        input_map=...); ConfigError (one line) for an impossible value, and nothing changes then."""
        with self._lock:
            unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(Options)})
            if unknown:
                raise ConfigError(f"unknown options {unknown}")
            self._options = dataclasses.replace(self._options, **changes)
            return self._options

    def shift_camera(self, index: int = 1, dx: float = 0.0, dy: float = 0.0, dz: float = 0.0,
                     yaw_deg: float = 0.0, pitch_deg: float = 0.0) -> None:
        """Nudge camera `index` (0 or 1) in the learner's world; the learner is never told.

        Refused (ValueError, one line; nothing changes) for non-finite values, a move longer than
        the work space, a turn of more than 30°, or a pose that loses sight of the box (World.shift_camera).
        """
        values = (dx, dy, dz, yaw_deg, pitch_deg)
        with self._exclusive():
            self.learner.world.shift_camera(index, *values)  # refuses too large a nudge, in one line
            self._camera_changed(f"camera {index + 1} moved by ({dx:g}, {dy:g}, {dz:g}), turned {yaw_deg:g}° yaw, "
                                 f"{pitch_deg:g}° pitch: the learner is not told")

    def restore_cameras(self) -> None:
        with self._exclusive():
            world = self.learner.world
            if not world.cameras_moved:
                self._message = "the cameras are where they were"
                return
            world.restore_cameras()
            self._camera_changed("cameras restored")

    def save_map(self, path: str | os.PathLike) -> Path:
        """Save the current network to `path` (a checked path inside the maps folder; see Panel)."""
        with self._exclusive():  # the state of this very step, not the mirror's last
            written = save_learner(self.learner, path)
            self._message = f"saved map {written.name} (step {self.learner.t})"
        return written

    def load_map(self, path: str | os.PathLike) -> Learner:
        """Replace the network by the one saved at `path`; MapFileError (one line) changes nothing."""
        # The app shows and trains one network: of a map of several (one per seed, e.g. from
        # `vmc curve --save-final`), the first, going on exactly as it would have in the whole.
        learner = load_learner(path, network=0)  # slow part (about 0.3 s), outside the lock
        total = map_networks(path)
        seed = int(learner.config.seeds[0])
        with self._exclusive():
            robot = self._robot_for(learner.config)
            self._schedules = learner.config.schedules
            self._install(learner, robot, seed)
            self._message = f"loaded map {Path(path).name}: step {learner.t}, {robot}, seed {seed}" + (
                f" (the first of its {total} networks)" if total > 1 else "")
        return learner

    def _robot_for(self, config: Config) -> str:
        """The robot entry of a loaded configuration's arm; a new entry if it is none of them (lock held)."""
        def same(a, b) -> bool:
            a, b = str(a), str(b)
            return a == b or (os.path.isfile(a) and os.path.isfile(b) and os.path.samefile(a, b))

        for name, base in self._robots.items():
            if same(base.arm, config.arm) and base.ee_link == config.ee_link:
                return name
        # A map names only robots of this app: its header could name any path (e.g. /etc/passwd),
        # which Reset would then read and show to every visitor.
        raise MapFileError(f"the map was learned with arm {bounded(str(config.arm), 60)!r}, which is not one of "
                           f"this app's robots ({', '.join(self._robots)}); start the app with that arm (--urdf)")

    def set_schedules(self, t_max: float | None = None, **values: float) -> Schedules:
        """Change schedule values (eps_initial=..., sigma_out_final=..., t_max=...) of the running learner.

        Raises ConfigError (one line) for an impossible combination; nothing changes then.
        """
        with self._exclusive():
            current = self._schedules
            flat = {f"{f}_{end}": getattr(getattr(current, f), end)
                    for f in SCHEDULE_FIELDS for end in ("initial", "final")}
            unknown = sorted(set(values) - set(flat))
            if unknown:
                raise ConfigError(f"unknown schedule values {unknown}; known: {sorted(flat)}")
            flat.update(values)
            schedules = Schedules.from_values(current.eps.t_max if t_max is None else t_max, **flat)
            self._schedules = schedules
            self.learner.set_schedules(schedules)
            if self._running:
                self._run_to_t_max()  # a new t_max: the run now ends there
            return schedules

    def reproduce_book(self) -> None:
        """Fig. 11.7 live: a fresh network with the book's schedules, extend at 7000, stop at 10 000."""
        learner = self._build(self.robot, self.seed, Schedules())
        with self._exclusive():
            self._schedules = learner.config.schedules
            self._install(learner, self.robot, self.seed)
            self._follow_plan(Plan.book(eval_every=self.eval_every))
            self._speed = None
            self._running = True
            self._message = "reproducing the book: train, extend the last segment at 7000, stop at 10 000"

    def set_reach_target(self, xyz, learn: bool = False) -> Reach | None:
        """Reach for `xyz` with the learned map; with `learn`, also take one learning step there.

        None clears the target (the arm shows the learning movements again).
        """
        with (self._exclusive() if learn else self._lock):
            if xyz is None:
                self._reach_target = None
                return None
            x = np.asarray(xyz, dtype=float).reshape(3)
            if not np.all(np.isfinite(x)):
                raise ValueError(f"target must be three finite numbers, got {xyz!r}")
            self._reach_target = x
            if learn and self.learner.config.workspace.contains(x):
                self._driver.learn_at(x)
                self._after_steps()
            return self._reach()

    def trace_diagonal(self, points: int = 50) -> str:
        """Move along the work space's diagonal with the learned map (Fig. 11.10), no learning.

        The arm is then shown stepping along the path for TRACE_SECONDS; returns the smoothness line.
        """
        with self._lock:
            trace = trace_diagonal(self.learner, n=points)
            self._trace = (trace, time.monotonic())
            self._message = "diagonal: " + smoothness(trace.thetas, trace.targets).line()
            return self._message

    def close(self) -> None:
        with self._lock:
            self._halt()
            self._running = False
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=5)
        self._link.close()

    @property
    def trainer_pid(self) -> int | None:
        """The learner process's id while there is one (for benchmarks and tests)."""
        return self._link.pid

    # --- the learner process ----------------------------------------------------------------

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
        self._message = f"training in the app's own process ({reason})"

    # --- queries ----------------------------------------------------------------------------

    def snapshot(self) -> Snapshot:
        with self._lock:
            lrn = self.learner
            reach = self._reach() if self._reach_target is not None else None
            pose = target = gross = final = winner = target_u = seen_gross = seen_final = None
            path = path_targets = None
            trace = self._tracing()
            if trace is not None:
                (trace, i), path, path_targets = trace, trace[0].positions, trace[0].targets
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
                path=path, path_targets=path_targets,
                cameras=world.cameras, workspace=lrn.config.workspace, lattice_shape=tuple(lrn.config.lattice_shape),
                input_map=lrn.config.input_map, cameras_moved=bool(getattr(world, "cameras_moved", False)),
                robots=self.robots, options=self._options,
                network=self._network,
            )

    def _tracing(self):
        """(trace, index of the point shown) while a traced path plays, else None (lock held)."""
        if self._trace is None:
            return None
        trace, started = self._trace
        elapsed = time.monotonic() - started
        if elapsed > TRACE_SECONDS + TRACE_HOLD:
            self._trace = None
            return None
        i = min(len(trace.thetas) - 1, int(elapsed / TRACE_SECONDS * len(trace.thetas)))
        return trace, i

    # --- the session's thread: following the learner process, or training here ------------------

    def _loop(self) -> None:
        while not self._stop.is_set():
            if not self._running:
                self._wake.wait(0.1)
                self._wake.clear()
                continue
            if self._link.enabled:
                self._follow()
                continue
            speed = self._speed
            if speed is None:
                n = self._driver.batch(self.batch_seconds)
            else:
                n = max(1, int(round(speed * 0.05)))
            started = time.perf_counter()
            with self._lock:
                if self._running:
                    self._learn(n)
            if speed is not None:
                self._wake.wait(max(0.0, n / speed - (time.perf_counter() - started)))
                self._wake.clear()
            else:
                time.sleep(0)  # let the push loop and GUI callbacks have the interpreter

    def _follow(self) -> None:
        """Keep a run going in the learner process and the mirror up to date with it."""
        if not self._link.started:
            self._link.start(self._lock, lambda: not self._stop.is_set())
        with self._lock:
            if self._running and not self._link.running and self._link.enabled and self._link.started:
                self._start_run()
        self._link.follow(self._lock)

    def _learn(self, n: int, resume: bool = False) -> None:
        """Take n steps by the plan, through its evaluations and changes (lock held). `resume`: past
        a stop of the plan (the Step button), not past its end."""
        if resume:
            self._driver.resume()
        steps = self._driver.train(n)
        if steps:
            self._after_steps(steps)
        if self._driver.error is not None or self._driver.stopped:
            self._stopped(self._driver.error)

    def _stopped(self, error: str | None = None) -> None:
        """The plan ended or stopped, or an error stopped learning (lock held)."""
        self._running = False
        plan = self._driver.plan
        if error is not None:
            self._message = f"learning stopped: {error}"
        elif plan.name == "book" and self.learner.t >= plan.steps:
            self._message = "book run done: " + self.history.summary(plan.quoted)
        elif plan.steps is None and self.learner.t == self._schedules.end_step:
            self._message = (f"reached t_max = {self.learner.t}: paused. Run keeps going past it "
                             f"(the schedules hold their final values)")
        else:
            self._message = f"paused at step {self.learner.t}, as planned"
        if error is not None or (plan.steps is not None and self.learner.t >= plan.steps):
            self._follow_plan(Plan(eval_every=self.eval_every))  # Run goes on from here, open-ended

    @property
    def _throttled(self) -> bool:
        """Running as fast as it goes without a plan: evaluations for the plot no more often than it
        can show them (EVAL_PERIOD, and every 1000 steps): each costs as much as a few steps."""
        plan = self._driver.plan  # open-ended but for the pause at t_max
        return self._running and self._speed is None and plan.steps is None and all(
            e.kind == "stop" for e in plan.events)

    def _wants_evaluation(self, t: int) -> bool:
        return not self._throttled or self._throttle(t)

    def _after_steps(self, k: int = 1) -> None:
        self._total += k
        now = time.perf_counter()
        self._done.append((now, self._total))
        # Kept by age, not by count: states come 20 to some hundred times a second (evaluations,
        # batches in this process), and the readout must still span its RATE_SECONDS.
        while self._done[0][0] < now - 2 * RATE_SECONDS:
            self._done.popleft()
        self._announce_alarms()

    def _announce_alarms(self) -> None:
        """Mark and say when fast re-learning noticed a change in the network shown (lock held)."""
        rl = self.learner.relearn
        if rl is None or len(rl.alarms) <= self._alarms_seen:
            return
        new, self._alarms_seen = rl.alarms[self._alarms_seen:], len(rl.alarms)
        for k, step in new:
            if k == 0:
                self.history.mark(step, "noticed")
                self._message = alarm_text(rl, 0, step)

    def _on_event(self, event: Event) -> None:
        """The driver's hook: the plan changed the world (or stopped) at this step (lock held)."""
        self._changed(event.kind, event.at)

    def _changed(self, kind: str, t: int) -> None:
        """Mark a change of the world on the plot; an arm change redraws the arm (lock held)."""
        if kind in ("extend", "restore"):
            self._arm_version += 1
            self.history.mark(t, kind)
        elif kind == "shift":
            self.history.mark(t, "camera")

    def _arm_changed(self, kind: str) -> None:
        self._changed(kind, self.learner.t)
        self._driver.evaluate()

    def _camera_changed(self, message: str) -> None:
        self._changed("shift", self.learner.t)
        self._message = message
        self._driver.evaluate()

    def _evaluate(self, learner: Learner) -> None:
        """The driver's evaluation hook: a point of the error plot (vmc.experiments.protocol.Driver). A point that
        is not finite is divergence: not plotted, learning stops and the message line says so."""
        point = evaluation(learner, self.eval_targets)
        problem = not_finite(learner, point)
        if problem is None:
            self.history.add(*point)
            return
        self._driver.error, self._driver.stopped = problem, True
        self._running = False
        self._message = f"learning stopped: {problem}"

    def _rate(self) -> float:
        if not self._running or len(self._done) < 2:
            return 0.0
        t1, n1 = self._done[-1]
        # Over the last RATE_SECONDS: a readout that follows a change of speed within a second or two.
        t0, n0 = next((t, n) for t, n in self._done if t >= t1 - RATE_SECONDS)
        if time.perf_counter() - t1 > 1.0 or t1 <= t0:
            return 0.0
        return (n1 - n0) / (t1 - t0)

    def _reach(self) -> Reach | None:
        x = self._reach_target
        world = self.learner.world
        try:
            r = self.learner.reach(x, corrections=1)
        except ValueError:  # not seen by both cameras
            return None
        return Reach(x.copy(), r["winner"], r["thetas"], r["positions"], r["errors"],
                     r["inside_workspace"], world.look(x[None], 0, True)[0], world.look(r["positions"], 0, True))


def alarm_text(relearn, k: int, step: int) -> str:
    """What the change detector of network k said at its alarm at `step`, in words."""
    verdict = int(relearn.verdict[k])
    kind = {1: "a camera moved", -1: "the arm changed"}.get(verdict, "a change of unknown kind")
    how = " (epipolar test)" if verdict else ""
    return (f"the cameras noticed a change at step {step}: {kind}{how}; fast re-learning for "
            f"{relearn.config.duration} steps")


def check_seed(seed) -> int:
    """A seed from the panel or the command line: a whole number in 0..SEED_MAX (ConfigError otherwise)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, float, np.integer, np.floating)):
        raise ConfigError(f"seed must be a whole number, got {seed!r}")
    if not math.isfinite(seed) or seed != int(seed):
        raise ConfigError(f"seed must be a whole number, got {seed}")
    if not 0 <= seed <= SEED_MAX:
        raise ConfigError(f"seed must be in 0..{SEED_MAX}, got {int(seed)}")
    return int(seed)

