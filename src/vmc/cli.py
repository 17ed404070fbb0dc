"""The `vmc` command: `vmc curve`, `vmc figures`, `vmc compare`, `vmc sweep`, `vmc bench`, ...

Heavy modules are imported inside the commands, so `vmc --help` starts quickly (no viser, no
matplotlib). A bad value on the command line or in the configuration prints one line,
`vmc: error: <message>`, and exits with status 2; no traceback (set VMC_DEBUG=1 to see one for
errors that are not plain bad values).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from .core.checks import first_line
from .core.schedules import SCHEDULE_NAMES

EXIT_USAGE = 2

SCHEDULE_HELP = {
    "eps": "ε, step size of w (input map)",
    "eps_out": "ε', step size of θ and A (output maps)",
    "sigma": "σ, neighbourhood width for w",
    "sigma_out": "σ', neighbourhood width for θ and A (0 and 0: no cooperation)",
}


class UsageError(Exception):
    """A bad command-line value; printed as one line, exit status 2."""


class OutputError(Exception):
    """An output that could not be written after the work (a full disk); one line, exit status 1."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (`vmc: error: ...`) instead of usage + message."""

    def error(self, message):
        raise UsageError(f"{message} (see '{self.prog} --help')")


# --- value types -----------------------------------------------------------------------------------


def _int_at_least(minimum: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value
    return parse


def _float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def _lattice(text: str) -> tuple[int, int, int]:
    parts = text.lower().replace("×", "x").split("x")
    try:
        shape = tuple(int(p) for p in parts)
    except ValueError:
        shape = ()
    from .model.config import LATTICE_MIN

    if len(shape) != 3 or min(shape) < LATTICE_MIN:
        raise argparse.ArgumentTypeError(f"expected three sizes >= {LATTICE_MIN} like 7x12x4, got {text!r}")
    return shape


def _floats(text: str) -> tuple[float, ...]:
    return tuple(_float(p) for p in text.split(","))


def _steps_list(text: str) -> tuple[int, ...]:
    try:
        steps = tuple(int(p) for p in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected step counts like 0,2000,6000, got {text!r}") from None
    if any(s < 0 for s in steps) or list(steps) != sorted(set(steps)):
        raise argparse.ArgumentTypeError(f"step counts must be >= 0 and increasing, got {text!r}")
    return steps


# --- the parser ------------------------------------------------------------------------------------


def _model_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("arm and network")
    g.add_argument("--arm", "--urdf", dest="arm", default="arm3", metavar="NAME|PATH",
                   help="a robot name in robots/ (arm3, arm5) or a URDF path (default arm3); any serial chain "
                        "of revolute, continuous, prismatic and fixed joints up to --ee-link")
    g.add_argument("--ee-link", default="end_effector", help="end-effector link of the URDF (default end_effector)")
    g.add_argument("--robot", default=None, metavar="NAME",
                   help="a well-known arm from the gallery (vmc robots lists them: ur5, panda, xarm7, ...): its URDF, "
                        "end-effector link (--ee-link overrides it) and automatic scene")
    g.add_argument("--config", default=None, metavar="FILE",
                   help="a TOML file with the scene, lattice, schedules, init and rule (examples/*.toml, "
                        "docs/any-robot.md); flags given here override it")
    g.add_argument("--auto-scene", action="store_true",
                   help="derive the work-space box and the cameras from the arm's reach (the book's set-up, scaled)")
    g.add_argument("--lattice", type=_lattice, default=(7, 12, 4), metavar="AxBxC",
                   help="lattice shape (default 7x12x4)")
    g.add_argument("--init", choices=("workspace", "book"), default="workspace",
                   help="initial θ_r and A_r: 'workspace' (end effector inside the work space, the default) "
                        "or 'book' (the literal text, A ±10)")
    rare = p.add_argument_group("rare settings (these and every other field in a TOML file: --config FILE)")
    rare.add_argument("--a-range", type=_float, default=None, metavar="X",
                   help="A_r entries uniform in [-X, X] (default: 1 for workspace, 10 for book)")
    rare.add_argument("--theta-low", type=_floats, default=None, metavar="a,b,c",
                   help="lower bounds of the initial θ_r, one per joint (default: the URDF's limits)")
    rare.add_argument("--theta-high", type=_floats, default=None, metavar="a,b,c",
                   help="upper bounds of the initial θ_r, one per joint")
    r = p.add_argument_group("the learning rule (defaults depart from the book where it does not converge; see README)")
    r.add_argument("--metric", choices=("balanced", "euclidean"), default="balanced",
                   help="camera-space distance: 'balanced' weighs each camera by the spread of the targets' "
                        "images in it (default), 'euclidean' is the book's")
    r.add_argument("--max-theta-step", type=_float, default=0.5, metavar="RAD",
                   help="trust region of step 7: |θ* - θ_s| at most RAD (default 0.5; 0 = none, the book)")
    r.add_argument("--null-space", choices=("learned", "none"), default="learned",
                   help="redundant arms (more than 3 joints): 'learned' removes the null space of a learned "
                        "forward Jacobian from A* (default; docs/redundant.md), 'none' is the book's rule")
    rare.add_argument("--null-space-explore", type=_float, default=0.05, metavar="RAD",
                   help="with --null-space learned: one exploratory move of RAD in the learned null space per "
                        "step, teaching the forward Jacobian (default 0.05; 0 = none)")
    rare.add_argument("--midrange-gain", type=_float, default=0.0, metavar="B",
                   help="with --null-space learned: pull θ* toward mid-range joint angles within the null "
                        "space, θ* -= B N (θ* - θ⁰) (eq. 11.17; default 0)")
    r.add_argument("--book", action="store_true",
                   help="the literal rules of the text: --init book --metric euclidean --max-theta-step 0 "
                        "--null-space none")
    s = p.add_argument_group("schedules x(t) = x_i (x_f / x_i)^(t / t_max), docs/model.md §4")
    for name, what in ((n, SCHEDULE_HELP[n]) for n in SCHEDULE_NAMES):
        flag = name.replace("_", "-")
        s.add_argument(f"--{flag}-initial", type=_float, default=None, metavar="X", help=f"{what}: initial value")
        s.add_argument(f"--{flag}-final", type=_float, default=None, metavar="X", help=f"{what}: final value")
    s.add_argument("--t-max", type=_float, default=10_000, metavar="T", help="schedule length (default 10000)")
    x = p.add_argument_group("beyond the book (docs/beyond-the-book.md)")
    x.add_argument("--sensor", default=None, metavar="PX[:MODE[:NOISE]]",
                   help="real cameras: PX pixels across each sensor, MODE center (default), centroid (1/10 px) "
                        "or exact, Gaussian noise NOISE pixels; e.g. 1024:centroid:0.3. Or rendered[:PX[:MARKER]]: "
                        "cameras that render pictures and find the marker in them (docs/cameras.md), e.g. rendered:512")
    x.add_argument("--relearn", action="store_true",
                   help="notice a sudden change from the cameras and re-learn fast (vmc.beyond.relearn)")
    x.add_argument("--rapid", action="store_true",
                   help="learn to reach in hundreds of movements: shorter schedules, replayed targets and a "
                        "self-model fitted from the moves (vmc.beyond.rapid)")
    x.add_argument("--input-map", choices=("lattice", "gas"), default="lattice",
                   help="the book's Kohonen lattice (default) or a neural gas")
    x.add_argument("--nodes", type=_int_at_least(2), default=None, metavar="N",
                   help="number of nodes: any N for the gas, 336, 168, 100, 50 or 24 for the lattice")
    p._action_groups.remove(rare)  # listed last in --help: the rare settings after the common ones
    p._action_groups.append(rare)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="vmc", description="Visuomotor coordination of a robot arm with a self-organising "
                                             "map of local linear maps (Ritter, Martinetz & Schulten, ch. 11).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    c = sub.add_parser("curve", help="learning curve of the positioning error (Fig. 11.7): curve.csv, curve.png",
                       usage="vmc curve --out DIR [--seeds K] [--steps T] [--arm NAME|PATH] [--config FILE] "
                             "[options]",
                       description="Learn with several seeds in lockstep; every --eval-every steps measure the "
                                   "mean positioning error on fresh targets with learning off (docs/model.md §5).")
    c.add_argument("--out", required=True, metavar="DIR", help="output directory (created if needed)")
    c.add_argument("--seeds", type=_int_at_least(1), default=8, metavar="K", help="number of seeds (default 8)")
    c.add_argument("--seed-base", type=_int_at_least(0), default=0, metavar="S",
                   help="seeds are S, S+1, ..., S+K-1 (default 0)")
    c.add_argument("--steps", type=_int_at_least(0), default=10_000, metavar="T",
                   help="learning steps (default 10000)")
    c.add_argument("--extend-at", type=_int_at_least(0), default=None, metavar="T",
                   help="lengthen the last segment after T steps, measuring just before and after; 0: never "
                        "(default 7000 when the run is that long, else never)")
    c.add_argument("--no-extend", action="store_true", help="never lengthen the last segment")
    c.add_argument("--extension", type=_float, default=None, metavar="D",
                   help="how much the last segment is lengthened (default 0.05, the book's; in an automatic "
                        "scene the same share of the arm's reach)")
    c.add_argument("--eval-every", type=_int_at_least(1), default=100, metavar="T",
                   help="steps between evaluations (default 100)")
    c.add_argument("--eval-targets", type=_int_at_least(1), default=1000, metavar="M",
                   help="fresh targets per evaluation (default 1000)")
    c.add_argument("--no-plot", action="store_true", help="write curve.csv only, no curve.png")
    c.add_argument("--quiet", action="store_true", help="no progress on stderr")
    c.add_argument("--save-final", default=None, metavar="FILE",
                   help="save the trained networks to FILE (.npz) at the end (not if learning diverged)")
    shift = c.add_argument_group("a camera shift instead of the extension (vmc compare for more)")
    shift.add_argument("--shift-camera", type=int, choices=(1, 2), default=2, help="camera --shift-at moves (default 2)")
    shift.add_argument("--shift-at", type=_int_at_least(1), default=None, metavar="T",
                   help="move camera --shift-camera after T steps (the learner is not told); no extension then")
    shift.add_argument("--shift", default="0.02,0,0.01,1,0.5", metavar="dx,dy,dz,yaw,pitch",
                       help="the camera's move (length units) and turn (degrees) (default 0.02,0,0.01,1,0.5)")
    _model_options(c)
    c.set_defaults(run=cmd_curve)

    f = sub.add_parser("figures", help="Fig. 11.4-11.6 at several stages of learning (PNG files)",
                       description="Train one network and draw, at each stage, the lattice in both camera "
                                   "images (fig11_4.png), the residuals of θ_r (fig11_5.png) and the "
                                   "Jacobian test tripods (fig11_6.png).")
    f.add_argument("--out", required=True, metavar="DIR", help="output directory (created if needed)")
    f.add_argument("--seed", type=_int_at_least(0), default=0, help="seed of the network (default 0)")
    f.add_argument("--steps", type=_steps_list, default=(0, 2000, 6000), metavar="T1,T2,...",
                   help="stages in learning steps (default 0,2000,6000)")
    f.add_argument("--delta", type=_float, default=0.03, metavar="D",
                   help="length of the Jacobian test moves (default 0.03)")
    f.add_argument("--quiet", action="store_true", help="no progress on stderr")
    _model_options(f)
    f.set_defaults(run=cmd_figures)

    m = sub.add_parser("reach", help="reach one target with a saved map: joint angles and errors",
                       description="Load a map saved by 'vmc curve --save-final' or the app, reach the target "
                                   "(x, y, z) with the gross move and the corrections, and print the joint "
                                   "angles and the distance to the target after each move.")
    m.add_argument("--map", required=True, metavar="FILE", help="a saved map (.npz)")
    m.add_argument("xyz", type=_float, nargs=3, metavar="X", help="the target, in world length units")
    m.add_argument("--corrections", type=_int_at_least(0), default=2, metavar="N",
                   help="corrective moves after the gross move (default 2)")
    m.add_argument("--network", type=_int_at_least(0), default=0, metavar="K",
                   help="which of the map's networks (one per seed, default 0)")
    m.set_defaults(run=cmd_reach)

    pa = sub.add_parser("path", help="Fig. 11.10: the arm along the work space's diagonal (path_<arm>.png, smoothness)",
                        description="Learn with several seeds in lockstep, then command the end effector along the "
                                    "work space's diagonal and measure the largest joint-angle jump between "
                                    "consecutive points against the typical one (docs/redundant.md).")
    pa.add_argument("--out", required=True, metavar="DIR", help="output directory (created if needed)")
    pa.add_argument("--seeds", type=_int_at_least(1), default=8, metavar="K", help="number of seeds (default 8)")
    pa.add_argument("--seed-base", type=_int_at_least(0), default=0, metavar="S",
                    help="seeds are S, S+1, ..., S+K-1 (default 0)")
    pa.add_argument("--steps", type=_int_at_least(0), default=6000, metavar="T",
                    help="learning steps before the path (default 6000)")
    pa.add_argument("--points", type=_int_at_least(2), default=50, metavar="M", help="path points (default 50)")
    pa.add_argument("--corrections", type=_int_at_least(0), default=1, metavar="C",
                    help="corrective moves at each path point (default 1)")
    _model_options(pa)
    pa.set_defaults(run=cmd_path)

    v = sub.add_parser("compare", help="several variants side by side in one figure: compare.csv/png/md",
                       description="Run each VARIANT (all seeds in lockstep) under the same protocol and change "
                                   "of the world; one CSV, one figure, a Markdown table with recovery steps.")
    v.add_argument("variants", nargs="+", metavar="VARIANT",
                   help="default (vmc's rule), book (the literal text), relearn, rapid, gas[:N], lattice[:N], "
                        "sensor:PX[:MODE[:NOISE]], rendered[:PX[:MARKER]]; join parts with '+', "
                        "e.g. relearn+sensor:1024, relearn+rendered:512")
    v.add_argument("--out", required=True, metavar="DIR", help="output directory (created if needed)")
    v.add_argument("--seeds", type=_int_at_least(1), default=8, metavar="K", help="number of seeds (default 8)")
    v.add_argument("--steps", type=_int_at_least(1), default=10_000, metavar="T", help="learning steps (default 10000)")
    v.add_argument("--change", choices=("extend", "shift", "none"), default="extend",
                   help="what happens to the world at --change-at (default extend)")
    v.add_argument("--change-at", type=_int_at_least(1), default=7000, metavar="T", help="(default 7000)")
    v.add_argument("--shift-camera", type=int, choices=(1, 2), default=2, help="camera that --change shift moves")
    v.add_argument("--shift", default="0.02,0,0.01,1,0.5", metavar="dx,dy,dz,yaw,pitch",
                   help="the camera's move and turn (default 0.02,0,0.01,1,0.5)")
    v.add_argument("--eval-every", type=_int_at_least(1), default=100, metavar="T", help="(default 100)")
    v.add_argument("--dense-every", type=_int_at_least(1), default=25, metavar="T",
                   help="steps between evaluations in the --dense-span steps after the change (default 25)")
    v.add_argument("--dense-span", type=_int_at_least(0), default=500, metavar="T", help="(default 500)")
    v.add_argument("--eval-targets", type=_int_at_least(1), default=1000, metavar="M", help="(default 1000)")
    v.add_argument("--title", default=None, help="figure title")
    v.add_argument("--no-plot", action="store_true", help="no compare.png")
    v.add_argument("--quiet", action="store_true", help="no progress on stderr")
    _model_options(v)
    v.set_defaults(run=cmd_compare)

    sw = sub.add_parser("sweep", help="many runs over schedules, robots and variants: one table, a summary, plots",
                        usage="vmc sweep SPEC --out DIR [--engine local|ray] [--workers N] [--address ADDR] "
                              "[options]",
                        description="Run every point of SPEC (a TOML file: a base configuration, the fields to "
                                    "vary as a grid, given points or random samples, seeds, steps and measures; "
                                    "docs/sweeps.md) with every seed: DIR/results.parquet (one row per run, "
                                    "written as results arrive), DIR/summary.md and plots. A killed sweep "
                                    "resumes where it stopped when run again with the same --out.")
    sw.add_argument("spec", metavar="SPEC", help="the sweep's TOML file")
    sw.add_argument("--out", required=True, metavar="DIR", help="output directory (created if needed)")
    sw.add_argument("--engine", choices=("local", "ray"), default="local",
                    help="local worker processes (default) or a Ray cluster (the extra [cluster])")
    sw.add_argument("--workers", type=_int_at_least(1), default=None, metavar="N",
                    help="local worker processes, or the CPUs of the local Ray cluster started without --address "
                         "(default: every core)")
    sw.add_argument("--address", default=None, metavar="ADDR",
                    help="with --engine ray: a running cluster (the address `ray start --head` prints; auto: "
                         "the one on this machine); default: start a local one")
    sw.add_argument("--retries", type=_int_at_least(0), default=2, metavar="R",
                    help="times a run is tried again after its worker died (default 2)")
    sw.add_argument("--lockstep", type=_int_at_least(1), default=8, metavar="K",
                    help="seeds of a point trained together by one learner where that is exact (default 8; the "
                         "results are the same with any K)")
    sw.add_argument("--dry-run", action="store_true", help="check SPEC and list its points; run nothing")
    sw.add_argument("--no-plot", action="store_true", help="no figures")
    sw.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    sw.set_defaults(run=cmd_sweep)

    ro = sub.add_parser("robots", help="the gallery of well-known arms for --robot NAME: joints, end-effector links",
                        description="List the gallery's arms (from the optional example-robot-data package).")
    ro.add_argument("--measure", action="store_true",
                    help="also learn each for --steps steps with 2 seeds in its auto scene: the README's table")
    ro.add_argument("--steps", type=_int_at_least(1), default=6000, help="steps of --measure (default 6000)")
    ro.add_argument("names", nargs="*", metavar="NAME", help="only these robots (with --measure)")
    ro.set_defaults(run=cmd_robots)

    b = sub.add_parser("bench", help="speed: learning steps per second, evaluation and full-curve times",
                       description="Measure the learner's speed on this machine against a plain NumPy reference.")
    b.add_argument("--quick", action="store_true", help="a short run (seconds), for tests")
    b.add_argument("--compile", action="store_true",
                   help="also time the first step of a process with an empty numba cache (compiling, a minute)")
    b.add_argument("--joints", action="store_true",
                   help="instead: the cost of a learning step and a move for arms of 3 to 12 joints")
    b.set_defaults(run=cmd_bench)
    return parser


def config_from_args(args, seeds: tuple[int, ...]):
    """The `Config` the command-line options describe (raises ConfigError on impossible values)."""
    from .model.config import Config, InitConfig, Schedules

    values = {}
    for name in SCHEDULE_NAMES:
        for end in ("initial", "final"):
            value = getattr(args, f"{name}_{end}")
            if value is not None:
                values[f"{name}_{end}"] = value
    book = getattr(args, "book", False)
    step = None if (book or args.max_theta_step == 0) else args.max_theta_step
    _apply_gallery_robot(args)
    config = Config(
        arm=args.arm, ee_link=args.ee_link, lattice_shape=args.lattice, seeds=seeds,
        schedules=Schedules.from_values(t_max=args.t_max, **values),
        init=InitConfig(kind="book" if book else args.init, a_range=args.a_range, theta_low=args.theta_low,
                        theta_high=args.theta_high),
        metric="euclidean" if book else args.metric,
        max_theta_step=step,
        extension=0.05 if getattr(args, "extension", None) is None else args.extension,
        null_space="none" if book else args.null_space,
        null_space_explore=args.null_space_explore,
        midrange_gain=args.midrange_gain,
    )
    from .experiments.variants import apply_flags

    return apply_flags(_with_scene(config, args, values), args)


def _apply_gallery_robot(args) -> None:
    """--robot NAME: the gallery arm's URDF and end-effector link (unless --ee-link is given), auto scene."""
    if getattr(args, "robot", None) is None:
        return
    from .world.gallery import robot

    entry = robot(args.robot)
    if args.arm != "arm3":
        raise UsageError(f"--robot {args.robot} and --arm/--urdf {args.arm} name two arms; give one")
    args.arm = str(entry.path)
    args.ee_link = entry.ee_link if args.ee_link == "end_effector" else args.ee_link
    args.auto_scene = True


# Config fields the model options set, with the flags and their defaults: with --config, a flag
# that differs from its default overrides the file.
_FLAG_FIELDS = {
    "arm": (("arm", "arm3"),), "ee_link": (("ee_link", "end_effector"),), "lattice_shape": (("lattice", (7, 12, 4)),),
    "init": (("init", "workspace"), ("a_range", None), ("theta_low", None), ("theta_high", None), ("book", False)),
    "metric": (("metric", "balanced"), ("book", False)), "max_theta_step": (("max_theta_step", 0.5), ("book", False)),
    "extension": (("extension", None),),
}


def _with_scene(config, args, schedule_values: dict):
    """Apply --config FILE and --auto-scene to the flags' `config`; check the scene of any arm."""
    from .io.config_file import FLAG_NAMES, check_config, merge_with_file, with_auto_scene

    if getattr(args, "config", None):
        overrides = {field: getattr(config, field) for field, flags in _FLAG_FIELDS.items()
                     if any(getattr(args, flag, default) != default for flag, default in flags)}
        default_seeds = getattr(args, "seeds", 8) == 8 and getattr(args, "seed_base", 0) == 0 \
            and getattr(args, "seed", 0) == 0
        t_max = None if args.t_max == 10_000 else args.t_max
        return merge_with_file(args.config, overrides, schedule_values=schedule_values, t_max=t_max,
                               auto=True if args.auto_scene else None, seeds=None if default_seeds else config.seeds,
                               default_seeds=config.seeds)
    if args.auto_scene:
        config = with_auto_scene(config, keep_extension=getattr(args, "extension", None) is not None)
        check_config(config, "--auto-scene", reach=False, names=FLAG_NAMES)
    else:  # joint counts, extension; and the book's scene may not suit another arm: say so
        check_config(config, f"arm {os.path.basename(str(config.arm))}", names=FLAG_NAMES,
                     reach=config.arm not in ("arm3", "arm5"))
    return config


class Progress:
    """A progress line on stderr: rewritten in place on a terminal, a new line every 10 % otherwise."""

    def __init__(self, label: str, enabled: bool = True, stream=None):
        self.label, self.enabled = label, enabled
        self.stream = stream if stream is not None else sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.started = time.perf_counter()
        self.shown = -1

    def __call__(self, t: int, total: int) -> None:
        if not self.enabled or total <= 0:
            return
        percent = int(100 * t / total)
        bucket = percent if self.tty else percent // 10 * 10
        if bucket == self.shown:
            return
        self.shown = bucket
        elapsed = time.perf_counter() - self.started
        eta = f", about {elapsed * (total - t) / t:.0f} s left" if 0 < t < total else ""
        line = f"{self.label}: step {t}/{total} ({percent} %), {elapsed:.0f} s{eta}"
        if self.tty:
            self.stream.write("\r" + line.ljust(72) + ("\n" if t >= total else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()


def _out_dir(path: str, flag: str = "--out", need: int = 4 << 20) -> str:
    """Create the output folder and check, before any work, that it takes files and has `need`
    bytes free (outputs that fail after an hour of learning are worse than a refusal now)."""
    from .io.maps import check_writable

    if not path:
        raise UsageError(f"{flag} '': give a folder")
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"cannot create output directory {path!r}: {exc.strerror}") from None
    check_writable(path, need, flag)
    return path


def _check_save_final(target: str | None, need: int) -> None:
    """--save-final FILE: a file name in an existing folder that takes a map of `need` bytes."""
    from .io.maps import check_writable

    if target is None:
        return
    folder = os.path.dirname(os.path.abspath(target)) if target else ""
    if not target or target.endswith(os.sep) or os.path.isdir(target):
        raise UsageError(f"--save-final {target!r}: give a file name (like maps/run1.npz)")
    if not os.path.isdir(folder):
        raise UsageError(f"--save-final {target}: folder {os.path.dirname(target)!r} does not exist")
    check_writable(folder, need, f"--save-final {target}")


def _written(path: str, write) -> str:
    """write(path), removing a half-written file if it fails (a full disk after the work)."""
    try:
        write(path)
    except OSError as exc:
        try:
            os.unlink(path)
        except OSError:
            pass
        raise OutputError(f"cannot write {path}: {exc.strerror or exc} (nothing half-written is left)") from None
    return path


def _check_sizes(args) -> None:
    """Refuse sizes this machine cannot hold (vmc.core.limits), before anything is built; the joint count
    is that of the smallest arm here (the arm's own is checked when the configuration has it)."""
    from .core import limits

    nodes = getattr(args, "nodes", None)
    if nodes is not None:
        what = f"--nodes {nodes}"
    else:
        nodes = args.lattice[0] * args.lattice[1] * args.lattice[2]
        what = "--lattice " + "x".join(map(str, args.lattice))
    limits.check_lattice(nodes, what)
    seeds = getattr(args, "seeds", 1)
    limits.check_networks(seeds, nodes, 3, f"--seeds {seeds}")
    if getattr(args, "eval_targets", None) is not None:
        limits.check_targets(args.eval_targets, seeds, nodes, 3, f"--eval-targets {args.eval_targets}")
    if isinstance(getattr(args, "steps", None), int) and getattr(args, "eval_every", None) is not None:
        limits.check_evaluations(args.steps, args.eval_every, seeds, f"--steps {args.steps}")
    if getattr(args, "points", None) is not None:
        limits.check_points(args.points, seeds, nodes, 3, f"--points {args.points}")


# --- the commands ----------------------------------------------------------------------------------


def _pictures_possible(args) -> None:
    """Name a missing matplotlib before any training starts, not after it."""
    import importlib.util

    if not getattr(args, "no_plot", False) and importlib.util.find_spec("matplotlib") is None:
        raise UsageError("pictures need matplotlib: pip install matplotlib (or pass --no-plot)")


def cmd_curve(args) -> int:
    from .core import limits
    from .experiments.curves import run_curve
    from .model.learner import Learner

    _check_sizes(args)
    if args.no_extend:
        extend_at = None
    elif args.extend_at is None:
        extend_at = 7000 if args.steps >= 7000 else None
    else:
        extend_at = args.extend_at or None
    if extend_at is not None and extend_at > args.steps:
        raise UsageError(f"--extend-at {extend_at} lies beyond --steps {args.steps} (use --no-extend to skip)")
    nodes = args.nodes or args.lattice[0] * args.lattice[1] * args.lattice[2]
    _check_save_final(args.save_final, args.seeds * limits.network_bytes(nodes, 3) // 3)
    config = config_from_args(args, tuple(range(args.seed_base, args.seed_base + args.seeds)))
    out = _out_dir(args.out)
    _pictures_possible(args)
    if args.shift_at is not None:
        from .experiments.variants import change_from_args, curve_with_change

        written, result = curve_with_change(config, change_from_args(args, args.steps), args,
                                            Progress("curve", not args.quiet))
        print("wrote " + ", ".join(written))
        diverged = result.curve.divergence()
        if diverged is not None:
            print(f"vmc: error: {diverged}", file=sys.stderr)
            return 1
        return 0
    learner = Learner(config)
    curve = run_curve(config, steps=args.steps, extend_at=extend_at, eval_every=args.eval_every,
                      eval_targets=args.eval_targets, progress=Progress("curve", not args.quiet), learner=learner)
    written = [_written(os.path.join(out, "curve.csv"), curve.write_csv)]
    if not args.no_plot:
        from .experiments.plots import plot_curve

        png = os.path.join(out, "curve.png")
        sigma_out = config.schedules.sigma_out
        title = (f"{os.path.basename(config.arm)}: positioning error, {len(curve.seeds)} seed(s), "
                 f"σ' {sigma_out.initial:g} → {sigma_out.final:g}")
        written.append(_written(png, lambda p: plot_curve(curve, p, title=title)))
    print(curve.summary())
    diverged = curve.divergence()  # the learner's guard stopped a seed, or its errors are NaN or infinite
    if args.save_final is not None and diverged is None:
        from .io.maps import save_learner

        written.append(str(save_learner(learner, args.save_final)))
    print("wrote " + ", ".join(written))
    if diverged is not None:  # never write a broken map (nor over a good one); status 1, as for a failure
        unsaved = "" if args.save_final is None else f"; not saving {args.save_final}"
        print(f"vmc: error: {diverged}{unsaved}", file=sys.stderr)
        return 1
    return 0


def cmd_figures(args) -> int:
    from .experiments.curves import figure_states
    from .experiments.plots import plot_figures

    _check_sizes(args)
    config = config_from_args(args, (args.seed,))
    out = _out_dir(args.out)
    _pictures_possible(args)
    states = figure_states(config, args.steps, delta=args.delta, progress=Progress("figures", not args.quiet))
    for path in plot_figures(states, out):
        print(f"wrote {path}")
    return 0


def cmd_reach(args) -> int:
    import numpy as np

    from .io.maps import load_learner

    learner = load_learner(args.map, lazy_urdf=True)  # yourdfpy only if the arm's URDF is used
    if args.network >= learner.K:
        raise UsageError(f"--network {args.network}: the map has {learner.K} network(s), 0..{learner.K - 1}")
    r = learner.reach(args.xyz, corrections=args.corrections, network=args.network)
    arm = learner.world.arm
    np.set_printoptions(precision=5, suppress=True)
    print(f"map {args.map}: {arm.name}, {learner.t} steps, seed {learner.config.seeds[args.network]}"
          f"{', last segment extended' if learner.extended else ''}")
    where = "inside" if r["inside_workspace"] else "OUTSIDE"
    print(f"target ({', '.join(f'{x:g}' for x in args.xyz)}), {where} the work space; joints: {', '.join(arm.joint_names)}")
    for i, (theta, error) in enumerate(zip(r["thetas"], r["errors"])):
        label = "gross move" if i == 0 else f"correction {i}"
        print(f"{label:>13}: θ = ({', '.join(f'{v:+.5f}' for v in theta)})  error {error:.6f}")
    return 0


def cmd_path(args) -> int:
    from .experiments.paths import path_test

    _check_sizes(args)
    config = config_from_args(args, tuple(range(args.seed_base, args.seed_base + args.seeds)))
    _pictures_possible(args)
    report = path_test(config, steps=args.steps, n_points=args.points, corrections=args.corrections,
                       out=_out_dir(args.out))
    print(report.summary())
    return 0


def cmd_compare(args) -> int:
    from .experiments.variants import Change, compare, parse_shift, parse_variant, table

    _check_sizes(args)
    base = config_from_args(args, tuple(range(args.seeds)))
    variants = [parse_variant(token, base) for token in args.variants]
    if args.change == "none":
        change = Change("none", 0)
    elif args.change == "shift":
        change = Change("shift", args.change_at, camera=args.shift_camera, shift=parse_shift(args.shift))
    else:
        change = Change("extend", args.change_at)
    if change.kind != "none" and change.at > args.steps:
        raise UsageError(f"--change-at {change.at} lies beyond --steps {args.steps}")
    out = _out_dir(args.out)
    _pictures_possible(args)
    bars = {}

    def progress(name, t, total):
        bars.setdefault(name, Progress(f"compare {name}", not args.quiet))(t, total)

    command = "vmc compare " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["compare"] else ""
    results = compare(variants, out, args.steps, change, args.eval_every, args.dense_every, args.dense_span,
                      args.eval_targets, args.title, not args.no_plot, progress, command)
    print(table(results))
    print("wrote " + ", ".join(os.path.join(out, f) for f in
                               ("compare.csv", "compare.md") + (() if args.no_plot else ("compare.png",))))
    diverged = [f"{r.name}: {line}" for r in results if (line := r.curve.divergence()) is not None]
    if diverged:
        print(f"vmc: error: {'; '.join(diverged)}", file=sys.stderr)
        return 1
    return 0


def cmd_sweep(args) -> int:
    from .experiments.sweep import Sweep
    from .experiments.sweep_report import summary
    from .experiments.sweep_runs import label
    from .experiments.sweep_spec import load_spec

    if args.address is not None and args.engine != "ray":
        raise UsageError("--address names a Ray cluster: give --engine ray too")
    spec = load_spec(args.spec)
    sweep = Sweep(spec, args.lockstep)  # every point checked before anything is written
    if args.dry_run:
        points = sweep.points
        print(f"{spec.source}: {len(points)} point(s) x {len(spec.seeds)} seed(s) = {spec.n_runs} runs of "
              f"{spec.steps} steps")
        for p in points[:20]:
            print(f"  point {p.index}: {label(p.values) or 'the base'}" + (f"  [cannot run: {p.failure}]" if p.failure else ""))
        if len(points) > 20:
            print(f"  ... and {len(points) - 20} more")
        return 0
    out = _out_dir(args.out)
    _pictures_possible(args)
    command = "vmc " + " ".join(sys.argv[1:]) if sys.argv[1:2] == ["sweep"] else ""
    try:
        result = sweep.run(out, args.engine, args.workers, args.address, args.retries, plot=not args.no_plot,
                           progress=not args.quiet, command=command)
    except KeyboardInterrupt:
        print(f"vmc: interrupted; the finished runs are kept in {out}: the same command resumes", file=sys.stderr)
        return 130
    columns = [n for n in result.rows[0] if n not in ("run", "point", "seed", "key", *result.fields)] if result.rows else []
    print(summary(result.rows, result.fields, columns, spec.name, correction=spec.measures.correction, limit=15)
          .replace(f"# {spec.name}\n\n", "", 1), end="")
    c = result.counts()
    deaths = f"; {result.worker_deaths} worker(s) died and were replaced" if result.worker_deaths else ""
    print(f"{result.ran} run(s) run now, {result.reused} found done; {c['ok']} ok, {c['diverged']} diverged, "
          f"{c['error']} failed; {result.seconds:.1f} s{deaths}")
    print("wrote " + ", ".join(str(f) for f in result.files))
    return 0


def cmd_robots(args) -> int:
    from .experiments.gallery import measure
    from .world.gallery import listing, robot

    for name in args.names:
        robot(name)  # an unknown name: one line, before anything runs
    if not args.measure:
        print(listing())
        return 0
    measure(args.names or None, steps=args.steps)
    return 0


def cmd_bench(args) -> int:
    from .experiments.bench import run_bench
    from .experiments.bench_joints import run_joints_bench

    if args.joints:
        run_joints_bench(quick=args.quick)
        return 0
    run_bench(quick=args.quick, compile_time=args.compile)
    return 0


def main(argv: list[str] | None = None) -> int:
    from .model.config import ConfigError
    from .core.limits import LimitError
    from .io.maps import MapFileError
    from .world.robot import RobotModelError
    from .core.threads import one_blas_thread

    one_blas_thread()  # small matrices: extra BLAS threads only cost (vmc.core.threads)

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return EXIT_USAGE
        return args.run(args)
    except (UsageError, ConfigError, RobotModelError, MapFileError, LimitError) as exc:
        print(f"vmc: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OutputError as exc:
        print(f"vmc: error: {exc}", file=sys.stderr)
        return 1
    except MemoryError as exc:  # past the size checks (vmc.core.limits): their estimates are not every byte
        if os.environ.get("VMC_DEBUG"):
            raise
        print(f"vmc: error: out of memory ({first_line(exc)}); try smaller sizes", file=sys.stderr)
        return 1
    except (ValueError, RuntimeError) as exc:  # ExperimentError, DivergenceError, no matplotlib, ...
        if os.environ.get("VMC_DEBUG"):
            raise
        print(f"vmc: error: {first_line(exc)} (VMC_DEBUG=1 shows the traceback)", file=sys.stderr)
        return EXIT_USAGE if isinstance(exc, ValueError) else 1
    except KeyboardInterrupt:
        print("vmc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
