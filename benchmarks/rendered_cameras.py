"""The rendered cameras measured (docs/cameras.md): learning from pictures against ideal cameras.

For each arm: the error after one correction at 6000 and 10 000 steps with rendered cameras
(median [min, max] over the seeds, and in % of the work space's longest edge), how many seeds
converged (error after one correction below 1 % of the box at 10 000 steps), the share of targets
drawn again and of learning steps with a move the cameras did not see, learning steps per second
with rendered cameras beside ideal cameras (one network, CPU time of this process, one thread),
and the centroid bias against the pinhole projection on unoccluded views.

    python benchmarks/rendered_cameras.py                       # the whole table (tens of minutes)
    python benchmarks/rendered_cameras.py --arms arm3 --seeds 8 --steps 10000
    python benchmarks/rendered_cameras.py --only speed,bias,pictures   # no learning runs: minutes
    python benchmarks/rendered_cameras.py --reference           # also the analytic sensor:512:centroid run
    python benchmarks/rendered_cameras.py --figure docs/cameras-panda.png    # the docs' picture

The bundled arms (arm3, arm5) learn in the book's scene with 8 seeds, the gallery's (ur5, panda,
xarm7; `pip install -e '.[robots]'`) in their automatic scenes with 2. `--pictures` times a full
640 × 480 picture of each camera (vmc.experiments.camera_view.camera_picture, one ray per pixel).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from vmc import Config, Learner
from vmc.core.threads import one_blas_thread
from vmc.experiments.cameras import centroid_bias
from vmc.experiments.curves import run_curve
from vmc.world.rendered import RenderedSensor
from vmc.world.sensors import SensorModel

BUNDLED = ("arm3", "arm5")
ARMS = ("arm3", "arm5", "ur5", "panda", "xarm7")


def config_for(arm: str, seeds: int, pixels: int = 512) -> Config:
    """The arm's configuration with rendered cameras of `pixels` (bundled: the book's scene)."""
    if arm in BUNDLED:
        config = Config(arm=arm, seeds=tuple(range(seeds)))
    else:
        from vmc.io.config_file import gallery_config

        config = gallery_config(arm, seeds=tuple(range(seeds)))
    return config.replace(rendered=RenderedSensor(pixels=pixels))


def steps_per_second(config: Config, steps: int, kernel: bool | None = None) -> float:
    """Learning steps per second of CPU time, one network, steps 100..100 + steps of a fresh learner."""
    learner = Learner(config.with_seeds((0,)))
    learner.step(100, kernel=kernel)
    started = time.process_time()
    learner.step(steps, kernel=kernel)
    return steps / (time.process_time() - started)


def cell(errors: np.ndarray, length: float) -> str:
    return (f"{np.median(errors):.5f} [{errors.min():.5f}, {errors.max():.5f}] "
            f"({100 * np.median(errors) / length:.2f} %)")


def learning_row(arm: str, seeds: int, steps: int, reference: bool) -> dict:
    config = config_for(arm, seeds)
    started = time.perf_counter()
    curve = run_curve(config, steps=steps, extend_at=None, eval_every=min(2000, steps))
    row = {"seconds": time.perf_counter() - started, "length": config.workspace.length, "seeds": seeds}
    for at in (6000, steps):
        errors = curve.at(at)
        row[at] = None if errors is None else errors[:, 1]
    final = curve.errors[-1, :, 1]
    row["converged"] = int(np.sum(final < 0.01 * config.workspace.length))
    shown = steps + np.array(curve.redrawn)
    row["redrawn"] = 100 * np.array(curve.redrawn) / shown
    row["unseen"] = 100 * np.array(curve.unseen) / steps
    if reference:
        analytic = config.replace(rendered=None, sensors=(SensorModel(512, "centroid"),) * 2)
        row["reference"] = run_curve(analytic, steps=steps, extend_at=None, eval_every=steps).errors[-1, :, 1]
    return row


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--arms", default=",".join(ARMS), help="comma-separated (default: %(default)s)")
    parser.add_argument("--seeds", type=int, default=None, help="seeds per arm (default 8 bundled, 2 gallery)")
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--speed-steps", type=int, default=1000)
    parser.add_argument("--bias-views", type=int, default=1000)
    parser.add_argument("--only", default="learning,speed,bias,pictures",
                        help="which parts: learning, speed, bias, pictures (default: all)")
    parser.add_argument("--reference", action="store_true",
                        help="also run the analytic sensor:512:centroid beside each arm (the target's yardstick)")
    parser.add_argument("--figure", default=None, metavar="PNG",
                        help="instead: both cameras' pictures of the Panda after 3000 rendered steps, to PNG")
    args = parser.parse_args(argv)
    if args.figure:
        figure(args.figure)
        return
    one_blas_thread()
    parts = set(args.only.split(","))
    print(f"rendered cameras, 512 px; {time.strftime('%Y-%m-%d %H:%M')}, load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    header = ["arm"]
    if "learning" in parts:
        header += ["seeds", "after 1 correction, 6000", "10 000", "converged", "targets redrawn", "moves unseen"]
        if args.reference:
            header += ["sensor:512:centroid, 10 000", "rendered / analytic"]
    if "speed" in parts:
        header += ["steps/s rendered", "ideal (compiled)", "ideal (NumPy rule)"]
    if "bias" in parts:
        header += ["bias median / 99th (px)"]
    if "pictures" in parts:
        header += ["640×480 picture (ms)"]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for arm in args.arms.split(","):
        cells = [arm]
        config = config_for(arm, 1)
        if "learning" in parts:
            seeds = args.seeds or (8 if arm in BUNDLED else 2)
            row = learning_row(arm, seeds, args.steps, args.reference)
            cells += [str(seeds), "—" if row[6000] is None else cell(row[6000], row["length"]),
                      cell(row[args.steps], row["length"]), f"{row['converged']} of {seeds}",
                      f"{np.median(row['redrawn']):.1f} % [{row['redrawn'].min():.1f}, {row['redrawn'].max():.1f}]",
                      f"{np.median(row['unseen']):.2f} % [{row['unseen'].min():.2f}, {row['unseen'].max():.2f}]"]
            if args.reference:
                ratio = np.median(row[args.steps]) / np.median(row["reference"])
                cells += [f"{np.median(row['reference']):.5f}", f"{ratio:.2f}×"]
        if "speed" in parts:
            ideal = config.replace(rendered=None)
            cells += [f"{steps_per_second(config, args.speed_steps):.0f}",
                      f"{steps_per_second(ideal, 20 * args.speed_steps):.0f}",
                      f"{steps_per_second(ideal, args.speed_steps, kernel=False):.0f}"]
        if "bias" in parts:
            from vmc.world.world import World

            lengths = centroid_bias(World.from_config(config), args.bias_views).lengths()
            cells += [f"{np.median(lengths):.3f} / {np.quantile(lengths, 0.99):.3f}"]
        if "pictures" in parts:
            cells += [picture_ms(config)]
        print("| " + " | ".join(cells) + " |", flush=True)


def picture_ms(config: Config) -> str:
    """Median wall time (ms) of a 640 × 480 picture of each camera, after 300 steps (best of 3 × 5)."""
    from vmc.experiments.camera_view import camera_picture

    learner = Learner(config)
    learner.step(300)
    out = []
    for camera in (0, 1):
        camera_picture(learner, camera)
        times = []
        for _ in range(15):
            started = time.perf_counter()
            camera_picture(learner, camera)
            times.append(time.perf_counter() - started)
        out.append(f"{1000 * np.median(times):.1f}")
    return " / ".join(out)


def figure(path: str, arm: str = "panda", steps: int = 3000) -> None:
    """Both cameras' 640 × 480 pictures of `arm` after `steps` rendered learning steps (seed 0; 3²
    rays per pixel), and below each the window of the learner's own 512-pixel sensor that the
    detector read for the last move, enlarged, with its centroid: a PNG (docs/cameras.md's figure)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vmc.experiments.camera_view import camera_picture
    from vmc.world.detect import detect
    from vmc.world.render import MARKER_COLOUR, render, sphere_windows

    learner = Learner(config_for(arm, 1))
    learner.step(steps)
    world = learner.world
    geometry, grids, P = world.scene(), world.grids(), world.rendered.pixels
    frames = world.body.frames(learner.pose)
    marker = geometry.marker_centres(frames)
    fig, axes = plt.subplots(2, 2, figsize=(12.8, 8.6), gridspec_kw={"height_ratios": [480, 380]})
    for c in range(2):
        axes[0, c].imshow(camera_picture(learner, c, (640, 480), samples=3))
        axes[0, c].set_title(f"camera {c + 1}: what it sees (the learner's sensor: the bright square)", fontsize=10)
        window, _ = sphere_windows(grids, [c], marker, world.radius)
        pixels = render(geometry, grids, [c], window, geometry.link_poses(frames), marker[:, None], MARKER_COLOUR[None],
                        world.rendered.samples)
        found, weight = detect(pixels, MARKER_COLOUR, window[:, :2], (P, P), world.rendered.min_area)
        row0, col0, h, w = window[0]
        axes[1, c].imshow(pixels[0], interpolation="nearest", extent=(col0, col0 + w, row0 + h, row0))
        axes[1, c].plot(*found[0], "x", color="red", markersize=12, mew=2)
        axes[1, c].set_title(f"the detector's window of camera {c + 1}'s {P}-pixel sensor (columns {col0}-{col0 + w}, "
                             f"rows {row0}-{row0 + h}):\nthe marker's centroid (×) at ({found[0, 0]:.2f}, "
                             f"{found[0, 1]:.2f}), {weight[0]:.1f} pixels of green", fontsize=9)
    for ax in axes.ravel():
        ax.set_xticks([]) if ax in axes[0] else None
        ax.set_yticks([]) if ax in axes[0] else None
    fig.suptitle(f"{arm}, rendered cameras after {steps} learning steps: the marker (green), the last target "
                 f"(magenta), the winner's w_r (red), every w_r (white)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    print(f"wrote {path}: {arm}, {steps} steps")


if __name__ == "__main__":
    os.environ.setdefault("VMC_THREADS", "1")  # one thread: the speeds are per core
    main()
