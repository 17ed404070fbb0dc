"""Where a sweep's runs run: worker processes on this machine (the default) or a Ray cluster.

Both engines take tasks from a `Batcher` (a few units, about `seconds` of work by the run time
measured so far, smaller toward the end so that no worker idles while another finishes a long
task) and hand every unit's rows to `on_rows(unit, rows)` as they come. A task's grouping never
changes a result (each unit trains its own learner), so the table is the same on either engine
with any number of workers.

`LocalEngine`: `workers` processes (spawned, so each starts clean), each with one BLAS thread and
VMC_THREADS=1 (the processes are the parallelism), sending each unit's rows as soon as it is done.
A worker that dies (killed, out of memory) is replaced; the units of its task that had not reported
run again, each alone, up to `retries` more times, then are rows with status "error" and the
reason. Workers die with the sweep (PR_SET_PDEATHSIG), so a killed sweep leaves nothing running.

`RayEngine`: tasks of one CPU on a Ray cluster (`ray.init(address)`, or a local one of `workers`
CPUs), a few per CPU in flight so that none waits for its next; Ray retries a task whose worker
died (max_retries), and a task that still fails is split, each unit alone, before its runs become
"error" rows. Ray is the optional extra `[cluster]`.

VMC_SWEEP_KILL_WORKER=PATH injects one fault: the first worker to start a unit while PATH does not
exist creates it and kills itself with SIGKILL (tests/test_sweep*.py check the retry with it).
"""

from __future__ import annotations

import collections
import contextlib
import ctypes
import logging
import multiprocessing
import multiprocessing.connection
import os
import signal
import time
from typing import Callable

from ..core.checks import first_line
from ..core.threads import one_blas_thread
from .sweep_runs import Unit, failed_row, run_unit
from .sweep_store import SweepError

# One thread of everything in a worker: the workers are the parallelism.
WORKER_ENV = {"VMC_THREADS": "1", "VMC_BLAS_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
              "MKL_NUM_THREADS": "1"}
KILL_ENV = "VMC_SWEEP_KILL_WORKER"
RAY_HINT = "pip install -e '.[cluster]' (or pip install 'ray>=2.60')"
OnRows = Callable[[Unit, list], None]


def cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


class Batcher:
    """Units handed out as tasks: about `seconds` of work each once a run's time is known (one unit
    before), never more than a fair share of what is left, and units to retry one by one first."""

    def __init__(self, units: list[Unit], workers: int, seconds: float = 1.0):
        self.queue = collections.deque(units)
        self.alone: collections.deque[Unit] = collections.deque()
        self.workers, self.seconds = max(1, workers), seconds
        self.runs_left = sum(len(u.keys) for u in units)
        self.measured_runs, self.measured_seconds = 0, 0.0

    def __bool__(self) -> bool:
        return bool(self.queue or self.alone)

    def next_task(self) -> list[Unit]:
        if self.alone:
            return [self.alone.popleft()]
        if not self.queue:
            return []
        target = 1.0
        if self.measured_runs:
            per_run = self.measured_seconds / self.measured_runs
            target = max(1.0, min(self.seconds / max(per_run, 1e-6), self.runs_left / (2 * self.workers)))
        task, runs = [], 0
        while self.queue and (not task or runs + len(self.queue[0].keys) <= target):
            unit = self.queue.popleft()
            task.append(unit)
            runs += len(unit.keys)
        return task

    def finished(self, unit: Unit, seconds: float | None) -> None:
        self.runs_left -= len(unit.keys)
        if seconds is not None:
            self.measured_runs += len(unit.keys)
            self.measured_seconds += seconds

    def retry(self, units) -> None:
        self.alone.extend(units)


def work(unit: Unit) -> tuple[list[dict], float]:
    """A unit's rows and its seconds, in a worker."""
    marker = os.environ.get(KILL_ENV)
    if marker:
        try:
            os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))  # exactly one worker wins
            os.kill(os.getpid(), signal.SIGKILL)
        except FileExistsError:
            pass
    started = time.perf_counter()
    rows = run_unit(unit)
    return rows, time.perf_counter() - started


def given_up(unit: Unit, reason: str) -> list[dict]:
    """Rows of a unit whose worker died more often than it may be retried."""
    return [failed_row(key, seed, "error", reason, unit.protocol, unit.change.kind != "none")
            for key, seed in zip(unit.keys, unit.config.seeds)]


@contextlib.contextmanager
def environment(values: dict):
    """os.environ with `values` while inside (spawned workers inherit it), then as it was."""
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _die_with(parent: int) -> None:
    """Have the kernel kill this process when its parent dies (Linux), so a killed sweep leaves no worker."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:  # it died before the call above
        os._exit(1)


def _worker_main(conn, parent: int) -> None:
    _die_with(parent)
    one_blas_thread()
    from ..model.learner import compiled_kernel

    compiled_kernel()  # numba imported while the sweep warms the cache up, before the first task
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        for unit in task:
            rows, seconds = work(unit)
            conn.send(("unit", unit.uid, rows, seconds))
        conn.send(("done",))


def death(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            return f"killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exited with status {exitcode}"


class _Slot:
    """A worker process, its end of the pipe, and the units of its task that have not reported."""

    def __init__(self, ctx):
        self.conn, child = ctx.Pipe()
        with environment(WORKER_ENV):
            self.proc = ctx.Process(target=_worker_main, args=(child, os.getpid()), daemon=True,
                                    name="vmc-sweep-worker")
            self.proc.start()
        child.close()
        self.task: dict[int, Unit] = {}
        self.busy = False  # a task sent, its "done" not yet received


class LocalEngine:
    """Worker processes on this machine (module docstring)."""

    name = "local"

    def __init__(self, workers: int | None = None, retries: int = 2, seconds: float = 0.5):
        self.workers = workers or cores()
        self.retries, self.seconds = retries, seconds
        self.deaths = 0
        self.slots: list[_Slot] = []

    def start(self) -> None:
        """Start the workers (they import vmc and numba meanwhile, then wait for their first task)."""
        ctx = multiprocessing.get_context("spawn")
        self.slots = [_Slot(ctx) for _ in range(self.workers)]

    def run(self, batcher: Batcher, on_rows: OnRows) -> None:
        ctx = multiprocessing.get_context("spawn")
        if not self.slots:
            self.start()
        slots = self.slots
        attempts: collections.Counter = collections.Counter()
        clean = False
        try:
            while True:
                for i, slot in enumerate(slots):
                    if not slot.busy and batcher:
                        task = batcher.next_task()
                        slot.task, slot.busy = {u.uid: u for u in task}, True
                        try:
                            slot.conn.send(task)
                        except OSError:  # it died idle: its task goes to a new worker
                            self._lost(slot, batcher, on_rows, attempts, count=False)
                            slots[i] = _Slot(ctx)
                busy = [s for s in slots if s.busy]
                if not busy:
                    break
                multiprocessing.connection.wait([s.conn for s in busy] + [s.proc.sentinel for s in busy])
                for i, slot in enumerate(slots):
                    if slot.busy and not self._serve(slot, batcher, on_rows):
                        self._lost(slot, batcher, on_rows, attempts)
                        slots[i] = _Slot(ctx)
            clean = True
        finally:
            for slot in slots:
                if clean:
                    with contextlib.suppress(OSError):
                        slot.conn.send(None)
                    slot.proc.join(5)
                if slot.proc.is_alive():
                    slot.proc.kill()
                    slot.proc.join()
            self.slots = []

    def close(self) -> None:
        """Stop workers started but never given a run (an error before the sweep ran)."""
        for slot in self.slots:
            slot.proc.kill()
            slot.proc.join()
        self.slots = []

    def _serve(self, slot: _Slot, batcher: Batcher, on_rows: OnRows) -> bool:
        """Take the worker's messages; False if it died."""
        try:
            while slot.conn.poll():
                message = slot.conn.recv()
                if message[0] == "unit":
                    _, uid, rows, seconds = message
                    unit = slot.task.pop(uid)
                    batcher.finished(unit, seconds)
                    on_rows(unit, rows)
                elif message[0] == "done":
                    slot.task, slot.busy = {}, False
        except (EOFError, OSError):
            return False
        return slot.proc.is_alive() or not slot.busy

    def _lost(self, slot: _Slot, batcher: Batcher, on_rows: OnRows, attempts, count: bool = True) -> None:
        """A worker died: the units of its task that had not reported run again (or give up)."""
        slot.proc.join(5)
        self.deaths += 1
        how = death(slot.proc.exitcode)
        for unit in slot.task.values():
            attempts[unit.uid] += count
            if attempts[unit.uid] > self.retries:
                batcher.finished(unit, None)
                on_rows(unit, given_up(unit, f"the worker running it died ({how}) {attempts[unit.uid]} times"))
            else:
                batcher.retry([unit])
        slot.task, slot.busy = {}, False


def _ray_task(units: list[Unit]) -> list[tuple[int, list[dict], float]]:
    one_blas_thread()
    return [(unit.uid, *work(unit)) for unit in units]


class RayEngine:
    """Tasks on a Ray cluster (module docstring)."""

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None, retries: int = 2,
                 seconds: float = 1.0):
        try:
            import ray
        except ImportError:
            raise SweepError(f"--engine ray needs Ray: {RAY_HINT}") from None
        self.ray = ray
        self.address, self.retries, self.seconds = address, retries, seconds
        self.started_here = False
        if not ray.is_initialized():
            try:
                ray.init(address=address, num_cpus=None if address else (workers or cores()),
                         include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise SweepError(f"cannot reach the Ray cluster at {address}: {first_line(exc)}") from None
            self.started_here = True
        self.workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
        env = dict(WORKER_ENV)
        if os.environ.get(KILL_ENV):
            env[KILL_ENV] = os.environ[KILL_ENV]
        self.remote = ray.remote(num_cpus=1, max_retries=retries)(_ray_task).options(
            runtime_env={"env_vars": env})

    def start(self) -> None:
        """Nothing to start: ray.init is done, and Ray starts its workers with the first tasks."""

    def run(self, batcher: Batcher, on_rows: OnRows) -> None:
        ray = self.ray
        flying: dict = {}
        try:
            while batcher or flying:
                while batcher and len(flying) < 2 * self.workers:
                    task = batcher.next_task()
                    flying[self.remote.remote(task)] = task
                done, _ = ray.wait(list(flying), num_returns=1)
                for ref in done:
                    task = flying.pop(ref)
                    try:
                        results = ray.get(ref)
                    except ray.exceptions.RayError as exc:
                        self._failed(task, exc, batcher, on_rows)
                        continue
                    units = {u.uid: u for u in task}
                    for uid, rows, seconds in results:
                        batcher.finished(units[uid], seconds)
                        on_rows(units[uid], rows)
        finally:
            for ref in flying:
                ray.cancel(ref, force=True)

    def _failed(self, task: list[Unit], exc: Exception, batcher: Batcher, on_rows: OnRows) -> None:
        if len(task) > 1:  # one bad unit must not take the others with it
            batcher.retry(task)
            return
        reason = f"the Ray task failed {self.retries + 1} times ({type(exc).__name__}: {first_line(exc)})"
        batcher.finished(task[0], None)
        on_rows(task[0], given_up(task[0], reason[:300]))

    def close(self) -> None:
        if self.started_here:
            self.ray.shutdown()
