"""What the live visualiser costs the learner, and how often the browser hears from it.

Prints learning steps per second of the headless learner against the learner inside the running
app with one headless Chromium connected (training at full speed in the app's learner process,
the push loop drawing both camera views and the arm), the CPU each part used (learner process,
the app's own process, the browser's processes), and the rate of scene updates: pushes made by
the app and WebSocket frames the browser received. Rounds alternate (headless, app, headless,
app, ...) because other work on the machine moves the numbers; the medians are compared.

    python benchmarks/bench_app.py [--rounds 3] [--seconds 4] [--robot arm3] [--no-browser]
                                   [--browser-cpus 1]

A headless Chromium renders the page continuously with software WebGL (SwiftShader), which takes
most of a core for itself; on a small machine it competes with the learner for the CPU, which a
browser on the user's own computer does not. `--browser-cpus 1` starts it confined to those CPUs
(`taskset`), as if it had a machine of its own, so that what is left is what the app costs.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

# The app's learner process runs with one BLAS thread (small matrices: threads only cost); so does
# the headless learner here, so that the two compare like with like.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from vmc import Config, Learner  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # `app/` lives at the repo root, not in src/
    sys.path.insert(0, str(ROOT))

from app.trainer import cpu_seconds  # noqa: E402  (one /proc reader for the learner process and the browser)

CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage"]


def browser_cpu_seconds() -> float:
    """CPU time of every Chromium process on the machine (the browser, its renderer and GPU process)."""
    total = 0.0
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if "chromium" in (entry / "cmdline").read_bytes().split(b"\0")[0].decode(errors="replace"):
                    total += cpu_seconds(int(entry.name))
            except OSError:
                continue
    return total


class FrameCounter:
    """Counts WebSocket frames the server sends (viser's client talks from a Web Worker, which
    Playwright's page events do not see), by wrapping the connection's send in this process."""

    def __init__(self):
        from websockets.asyncio.server import ServerConnection

        self.count, self._cls, self._send = 0, ServerConnection, ServerConnection.send
        counter = self

        async def send(conn, message, *args, **kwargs):
            counter.count += 1
            return await counter._send(conn, message, *args, **kwargs)

        ServerConnection.send = send

    def close(self) -> None:
        self._cls.send = self._send


STATUS_OBSERVER = """() => {
  window.__updates = 0;
  const seen = new Set();
  const watch = () => document.querySelectorAll('p, strong').forEach(el => {
    if (el.textContent.startsWith('step ') && !seen.has(el)) {
      seen.add(el);
      new MutationObserver(() => window.__updates++).observe(el, {characterData: true, childList: true, subtree: true});
    }
  });
  watch();
  new MutationObserver(watch).observe(document.body, {childList: true, subtree: true});
}"""


def app_rate(robot: str, seconds: float, browser) -> dict:
    """Train at full speed inside the app (with a browser page open, if given) for `seconds`."""
    from app import App

    app = App(port=0, robot=robot, environment_map=False)
    frames = FrameCounter()
    page = None
    try:
        if browser is not None:
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.goto(f"http://127.0.0.1:{app.port}")
            page.get_by_role("button", name="Step").wait_for(timeout=20_000)
            page.evaluate(STATUS_OBSERVER)
        app.session.step(200)
        app.session.run()
        # Let the learner process start, batch sizes and the page settle.
        assert wait(lambda: app.session.trainer_pid is not None and app.session.learner.t > 1000, 60)
        time.sleep(1.0)
        pid = app.session.trainer_pid
        t0, p0, f0 = app.session.learner.t, app.pushes, frames.count
        u0 = page.evaluate("window.__updates") if page else 0
        c0, l0, b0, start = time.process_time(), cpu_seconds(pid), browser_cpu_seconds(), time.perf_counter()
        time.sleep(seconds)
        elapsed = time.perf_counter() - start
        cpu, learner_cpu, browser_cpu = time.process_time() - c0, cpu_seconds(pid) - l0, browser_cpu_seconds() - b0
        steps = app.session.learner.t - t0
        result = {
            "steps": steps / elapsed,
            "steps_per_cpu": steps / max(learner_cpu, 1e-9),
            "learner_cores": learner_cpu / elapsed,
            "other_cores": cpu / elapsed,
            "browser_cores": browser_cpu / elapsed,
            "pushes": (app.pushes - p0) / elapsed,
            "frames": (frames.count - f0) / elapsed,
            "updates": ((page.evaluate("window.__updates") - u0) / elapsed) if page else float("nan"),
        }
        app.session.pause()
        if page is not None:  # the same page left open on the idle app: what the browser alone costs here
            result["headless_with_browser"] = headless_cpu_rate(robot, seconds)[0]
        return result
    finally:
        frames.close()
        if page is not None:
            page.close()
        app.close()


def wait(condition, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.05)
    return False


def headless_cpu_rate(robot: str, seconds: float) -> tuple[float, float]:
    """Steps per wall second and per CPU second of the plain learner in this thread."""
    learner = Learner(Config(arm=robot, seeds=(0,)))
    learner.step(200)
    start, c0, t0 = time.perf_counter(), time.thread_time(), learner.t
    while time.perf_counter() - start < seconds:
        learner.step(50)
    return (learner.t - t0) / (time.perf_counter() - start), (learner.t - t0) / (time.thread_time() - c0)


def confined_chromium(cpus: str, folder: str) -> str:
    """A launcher that starts Chromium (every process and thread of it) on `cpus` only."""
    taskset = shutil.which("taskset")
    if taskset is None:
        raise SystemExit("--browser-cpus needs taskset (Debian: apt-get install util-linux)")
    path = Path(folder) / "chromium"
    path.write_text(f'#!/bin/sh\nexec {taskset} -c {cpus} {CHROMIUM} "$@"\n')
    path.chmod(0o755)
    return str(path)


def main(rounds: int = 3, seconds: float = 4.0, robot: str = "arm3", use_browser: bool = True,
         browser_cpus: str | None = None) -> None:
    browser = pw = None
    folder = tempfile.TemporaryDirectory(prefix="vmc-bench-")
    if use_browser:
        from playwright.sync_api import sync_playwright

        executable = CHROMIUM if browser_cpus is None else confined_chromium(browser_cpus, folder.name)
        pw = sync_playwright().start()
        browser = pw.chromium.launch(executable_path=executable, args=FLAGS, headless=True)
    headless, inside = [], []
    try:
        for r in range(rounds):
            headless.append(headless_cpu_rate(robot, seconds))
            inside.append(app_rate(robot, seconds, browser))
            x = inside[-1]
            print(f"round {r + 1}: headless {headless[-1][0]:6.0f} steps/s ({headless[-1][1]:.0f} per CPU s) | "
                  f"app {x['steps']:6.0f} steps/s ({x['steps_per_cpu']:.0f} per learner CPU s; learner process "
                  f"{x['learner_cores']:.2f} cores, app process {x['other_cores']:.2f}, browser {x['browser_cores']:.2f})"
                  f" | {x['pushes']:.1f} pushes/s, "
                  f"{x['frames']:.1f} WebSocket frames/s sent, {x['updates']:.1f} status updates/s shown", flush=True)
    finally:
        if browser is not None:
            browser.close()
            pw.stop()
        folder.cleanup()
    med = lambda xs: statistics.median(xs)  # noqa: E731
    h, h_cpu = med(x[0] for x in headless), med(x[1] for x in headless)
    a, a_cpu = med(x["steps"] for x in inside), med(x["steps_per_cpu"] for x in inside)
    print(f"median wall clock: headless {h:.0f} steps/s, in the app {a:.0f} steps/s ({100 * (1 - a / h):.1f} % slower"
          f"{'' if not use_browser else ', one browser connected on this machine' if browser_cpus is None else f', one browser connected, confined to CPU {browser_cpus}'})")
    print(f"median per CPU second of learning: headless {h_cpu:.0f}, in the app's learner process {a_cpu:.0f} "
          f"({100 * (1 - a_cpu / h_cpu):.1f} % slower); CPU used: learner process "
          f"{med(x['learner_cores'] for x in inside):.2f} cores, the app's own process "
          f"{med(x['other_cores'] for x in inside):.2f}, the browser {med(x['browser_cores'] for x in inside):.2f}"
          f" (of {os.cpu_count()})")
    if use_browser:
        hb = med(x["headless_with_browser"] for x in inside)
        print(f"median headless learner while the browser page stays open (app idle): {hb:.0f} steps/s "
              f"({100 * (1 - hb / h):.1f} % slower: the browser's software WebGL competing for this machine's cores)")
    print(f"scene updates: {med(x['pushes'] for x in inside):.1f} pushes/s, {med(x['frames'] for x in inside):.1f} "
          f"WebSocket frames/s sent, {med(x['updates'] for x in inside):.1f} status-line updates/s rendered by the browser")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--robot", choices=("arm3", "arm5"), default="arm3")
    parser.add_argument("--no-browser", action="store_true")
    parser.add_argument("--browser-cpus", metavar="LIST", help="run the browser on these CPUs only (taskset -c LIST)")
    args = parser.parse_args()
    main(args.rounds, args.seconds, args.robot, not args.no_browser, args.browser_cpus)
