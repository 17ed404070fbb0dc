"""What the live visualiser costs the learner, and how often the browser hears from it.

Prints learning steps per second of the headless learner (in a process of its own) against the
learner inside the running app with one headless Chromium connected (training at full speed in
the app's learner process, the push loop drawing both camera views and the arm), the CPU each
part used (learner process, the app's own process, the browser's processes), the rate of scene
updates (pushes made by the app, WebSocket frames sent, frames the page drew). Each round times
the headless learner alone, beside a shell busy loop (`while :; do :; done`: what one more busy
CPU costs the learner here, whatever keeps it busy), the learner in the app, and the headless
learner beside the app while it draws a network learning at 20 steps/s (the scene moving as at
full speed, the page open): the same surroundings without the training. The machine's speed
drifts between rounds, so each slowdown is the median of the rounds' own ratios.

    python benchmarks/bench_app.py [--rounds 3] [--seconds 4] [--robot arm3] [--no-browser]
                                   [--browser-cpus 1] [--no-shadows] [--push-hz 10]

A headless Chromium renders the page with software WebGL (SwiftShader), which takes a core for
itself while the scene moves; on a small machine it competes with the learner for the CPU, which
a browser drawing with a GPU does not. `--browser-cpus 1` starts it confined to those CPUs
(`taskset`), as if it had a machine of its own.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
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


# Counts the frames the page draws: each frame clears the page's own framebuffer (shadow maps and
# other render targets are cleared too, but bound to a framebuffer of their own).
FRAME_COUNTER = """
window.__frames = 0;
for (const C of [WebGLRenderingContext, WebGL2RenderingContext]) {
  const clear = C.prototype.clear;
  C.prototype.clear = function (mask) {
    if (this.getParameter(this.FRAMEBUFFER_BINDING) === null) window.__frames++;
    return clear.call(this, mask);
  };
}
"""

STATUS_OBSERVER = """() => {
  window.__updates = 0;
  const seen = new Set();
  // The progress line is an HTML block (app/tabs/top.py) whose content is replaced at each update:
  // watch the element that holds it, which stays.
  const watch = () => document.querySelectorAll('div[title^="step "]').forEach(block => {
    const el = block.parentElement;
    if (el && !seen.has(el)) {
      seen.add(el);
      new MutationObserver(() => window.__updates++).observe(el, {characterData: true, childList: true, subtree: true});
    }
  });
  watch();
  new MutationObserver(watch).observe(document.body, {childList: true, subtree: true});
}"""


def app_rate(robot: str, seconds: float, browser, shadows: bool = True, push_hz: float = 10.0) -> dict:
    """Train at full speed inside the app (with a browser page open, if given) for `seconds`."""
    from app import App

    app = App(port=0, robot=robot, environment_map=False, shadows=shadows, push_hz=push_hz, speed=None)
    frames = FrameCounter()
    page = None
    try:
        if browser is not None:
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.add_init_script(FRAME_COUNTER)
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
        d0 = page.evaluate("window.__frames") if page else 0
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
            "drawn": ((page.evaluate("window.__frames") - d0) / elapsed) if page else float("nan"),
        }
        # The same surroundings (the page, if any, its scene moving as it just did: the app learning
        # at 20 steps/s, so that every push changes the scene) beside the headless learner (in a
        # process of its own): what everything but the training costs the learner here.
        app.session.set_speed(20.0)
        time.sleep(1.0)
        b1, s1 = browser_cpu_seconds(), time.perf_counter()
        result["beside"] = headless_cpu_rate(robot, seconds)[0]
        result["browser_cores_beside"] = (browser_cpu_seconds() - b1) / (time.perf_counter() - s1)
        app.session.pause()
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
    """Steps per wall second and per CPU second of the plain learner in a process of its own (in
    this one it would share the interpreter with the app's threads)."""
    out = subprocess.run([sys.executable, __file__, "--headless-only", "--robot", robot, "--seconds", str(seconds)],
                         capture_output=True, text=True, check=True).stdout.split()
    return float(out[0]), float(out[1])


def headless_here(robot: str, seconds: float) -> tuple[float, float]:
    """Steps per wall second and per CPU second of the plain learner in this thread."""
    learner = Learner(Config(arm=robot, seeds=(0,)))
    learner.step(200)
    start, c0, t0 = time.perf_counter(), time.thread_time(), learner.t
    while time.perf_counter() - start < seconds:
        learner.step(50)
    return (learner.t - t0) / (time.perf_counter() - start), (learner.t - t0) / (time.thread_time() - c0)


def busy_loop_rate(robot: str, seconds: float) -> float:
    """Steps per wall second of the plain learner while a shell busy loop keeps another CPU busy."""
    loop = subprocess.Popen(["sh", "-c", "while :; do :; done"])
    try:
        time.sleep(0.2)
        return headless_cpu_rate(robot, seconds)[0]
    finally:
        loop.kill()
        loop.wait()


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
         browser_cpus: str | None = None, shadows: bool = True, push_hz: float = 10.0) -> None:
    browser = pw = None
    folder = tempfile.TemporaryDirectory(prefix="vmc-bench-")
    if use_browser:
        from playwright.sync_api import sync_playwright

        executable = CHROMIUM if browser_cpus is None else confined_chromium(browser_cpus, folder.name)
        pw = sync_playwright().start()
        browser = pw.chromium.launch(executable_path=executable, args=FLAGS, headless=True)
    headless, inside, busy = [], [], []
    try:
        for r in range(rounds):
            headless.append(headless_cpu_rate(robot, seconds))
            busy.append(busy_loop_rate(robot, seconds))
            inside.append(app_rate(robot, seconds, browser, shadows, push_hz))
            x = inside[-1]
            print(f"round {r + 1}: headless {headless[-1][0]:6.0f} steps/s ({headless[-1][1]:.0f} per CPU s), "
                  f"beside a busy loop {busy[-1]:6.0f} | "
                  f"app {x['steps']:6.0f} steps/s ({x['steps_per_cpu']:.0f} per learner CPU s; learner process "
                  f"{x['learner_cores']:.2f} cores, app process {x['other_cores']:.2f}, browser {x['browser_cores']:.2f})"
                  f", beside the app drawing {x['beside']:6.0f} | {x['pushes']:.1f} pushes/s, "
                  f"{x['frames']:.1f} WebSocket frames/s sent, {x['updates']:.1f} status updates/s shown, "
                  f"{x['drawn']:.1f} frames/s drawn", flush=True)
    finally:
        if browser is not None:
            browser.close()
            pw.stop()
        folder.cleanup()
    med = lambda xs: statistics.median(list(xs))  # noqa: E731

    def cost(name: str, ratios: list[float], what: str) -> None:
        """A slowdown as the median (and range) of the per-round ratios: the machine's speed drifts
        between rounds (up to 2x here), and each round's phases are seconds apart."""
        c = sorted(100 * (1 - r) for r in ratios)
        print(f"{name:<44s} {med(c):5.1f} % slower (rounds {c[0]:.0f} to {c[-1]:.0f} %): {what}")

    where = ("no browser" if not use_browser else "one browser connected on this machine" if browser_cpus is None
             else f"one browser connected, confined to CPU {browser_cpus}")
    print(f"medians: headless {med(x[0] for x in headless):.0f} steps/s, in the app {med(x['steps'] for x in inside):.0f} "
          f"steps/s ({where}); CPU used in the app: learner process {med(x['learner_cores'] for x in inside):.2f} cores, "
          f"the app's own process {med(x['other_cores'] for x in inside):.2f}, the browser "
          f"{med(x['browser_cores'] for x in inside):.2f} (of {os.cpu_count()})")
    cost("the learner in the app, against headless:", [x["steps"] / h[0] for x, h in zip(inside, headless)],
         f"what the app{' and the browser' if use_browser else ''} cost")
    cost("headless, beside the app drawing:", [x["beside"] / h[0] for x, h in zip(inside, headless)],
         "the surroundings alone (the app learning at 20 steps/s, scene moving"
         + (f", the browser {med(x['browser_cores_beside'] for x in inside):.2f} cores)" if use_browser else ")"))
    cost("the learner in the app, against that:", [x["steps"] / x["beside"] for x in inside],
         "what training inside the app costs, the surroundings being equal")
    cost("headless, beside a shell busy loop:", [b / h[0] for b, h in zip(busy, headless)],
         "what one more busy CPU costs the learner on this machine")
    print(f"scene updates: {med(x['pushes'] for x in inside):.1f} pushes/s (push_hz {push_hz:g}), "
          f"{med(x['frames'] for x in inside):.1f} WebSocket frames/s sent, {med(x['updates'] for x in inside):.1f} "
          f"status-line updates/s rendered by the browser")
    if use_browser:
        drawn = med(x["drawn"] for x in inside)
        print(f"the page drew {drawn:.1f} frames/s{'' if shadows else ' (no shadows)'}, "
              f"{med(x['browser_cores'] / max(x['drawn'], 1e-9) for x in inside):.2f} browser CPU seconds a frame")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--robot", choices=("arm3", "arm5"), default="arm3")
    parser.add_argument("--no-browser", action="store_true")
    parser.add_argument("--browser-cpus", metavar="LIST", help="run the browser on these CPUs only (taskset -c LIST)")
    parser.add_argument("--no-shadows", action="store_true", help="the app without shadows (as python -m app --no-shadows)")
    parser.add_argument("--push-hz", type=float, default=10.0, help="the app's scene pushes per second (default 10)")
    parser.add_argument("--headless-only", action="store_true", help=argparse.SUPPRESS)  # one headless timing
    args = parser.parse_args()
    if args.headless_only:
        print(*headless_here(args.robot, args.seconds))
        raise SystemExit(0)
    main(args.rounds, args.seconds, args.robot, not args.no_browser, args.browser_cpus, not args.no_shadows, args.push_hz)
