"""The `vmc` command: `vmc curve`, `vmc figures`, `vmc bench`.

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

EXIT_USAGE = 2

SCHEDULE_FLAGS = (
    ("eps", "ε, step size of w (input map)"),
    ("eps_out", "ε', step size of θ and A (output maps)"),
    ("sigma", "σ, neighbourhood width for w"),
    ("sigma_out", "σ', neighbourhood width for θ and A (0 and 0: no cooperation)"),
)


class UsageError(Exception):
    """A bad command-line value; printed as one line, exit status 2."""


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
    if len(shape) != 3 or min(shape) < 1:
        raise argparse.ArgumentTypeError(f"expected three sizes >= 1 like 7x12x4, got {text!r}")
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
    g.add_argument("--arm", default="arm3", help="a robot name in robots/ (arm3, arm5) or a URDF path (default arm3)")
    g.add_argument("--ee-link", default="end_effector", help="end-effector link of the URDF (default end_effector)")
    g.add_argument("--lattice", type=_lattice, default=(7, 12, 4), metavar="AxBxC",
                   help="lattice shape (default 7x12x4)")
    g.add_argument("--init", choices=("workspace", "book"), default="workspace",
                   help="initial θ_r and A_r: 'workspace' (end effector inside the work space, the default) "
                        "or 'book' (the literal text, A ±10)")
    g.add_argument("--a-range", type=_float, default=None, metavar="X",
                   help="A_r entries uniform in [-X, X] (default: 1 for workspace, 10 for book)")
    g.add_argument("--theta-low", type=_floats, default=None, metavar="a,b,c",
                   help="lower bounds of the initial θ_r, one per joint (default: the URDF's limits)")
    g.add_argument("--theta-high", type=_floats, default=None, metavar="a,b,c",
                   help="upper bounds of the initial θ_r, one per joint")
    s = p.add_argument_group("schedules x(t) = x_i (x_f / x_i)^(t / t_max), SPEC.md §4")
    for name, what in SCHEDULE_FLAGS:
        flag = name.replace("_", "-")
        s.add_argument(f"--{flag}-initial", type=_float, default=None, metavar="X", help=f"{what}: initial value")
        s.add_argument(f"--{flag}-final", type=_float, default=None, metavar="X", help=f"{what}: final value")
    s.add_argument("--t-max", type=_float, default=10_000, metavar="T", help="schedule length (default 10000)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="vmc", description="Visuomotor coordination of a robot arm with a self-organising "
                                             "map of local linear maps (Ritter, Martinetz & Schulten, ch. 11).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    c = sub.add_parser("curve", help="learning curve of the positioning error (Fig. 11.7): curve.csv, curve.png",
                       description="Learn with several seeds in lockstep; every --eval-every steps measure the "
                                   "mean positioning error on fresh targets with learning off (SPEC.md §5).")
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
    c.add_argument("--extension", type=_float, default=0.05, metavar="D",
                   help="how much the last segment is lengthened (default 0.05)")
    c.add_argument("--eval-every", type=_int_at_least(1), default=100, metavar="T",
                   help="steps between evaluations (default 100)")
    c.add_argument("--eval-targets", type=_int_at_least(1), default=1000, metavar="M",
                   help="fresh targets per evaluation (default 1000)")
    c.add_argument("--no-plot", action="store_true", help="write curve.csv only, no curve.png")
    c.add_argument("--quiet", action="store_true", help="no progress on stderr")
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

    b = sub.add_parser("bench", help="speed: learning steps per second, evaluation and full-curve times",
                       description="Measure the learner's speed on this machine against a plain NumPy reference.")
    b.add_argument("--quick", action="store_true", help="a short run (seconds), for tests")
    b.set_defaults(run=cmd_bench)
    return parser


def config_from_args(args, seeds: tuple[int, ...]):
    """The `Config` the command-line options describe (raises ConfigError on impossible values)."""
    from .config import Config, InitConfig, Schedules

    values = {}
    for name, _ in SCHEDULE_FLAGS:
        for end in ("initial", "final"):
            value = getattr(args, f"{name}_{end}")
            if value is not None:
                values[f"{name}_{end}"] = value
    return Config(
        arm=args.arm, ee_link=args.ee_link, lattice_shape=args.lattice, seeds=seeds,
        schedules=Schedules.from_values(t_max=args.t_max, **values),
        init=InitConfig(kind=args.init, a_range=args.a_range, theta_low=args.theta_low, theta_high=args.theta_high),
        extension=getattr(args, "extension", 0.05),
    )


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


def _out_dir(path: str) -> str:
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"cannot create output directory {path!r}: {exc.strerror}") from None
    return path


# --- the commands ----------------------------------------------------------------------------------


def cmd_curve(args) -> int:
    from .experiments import run_curve

    if args.no_extend:
        extend_at = None
    elif args.extend_at is None:
        extend_at = 7000 if args.steps >= 7000 else None
    else:
        extend_at = args.extend_at or None
    if extend_at is not None and extend_at > args.steps:
        raise UsageError(f"--extend-at {extend_at} lies beyond --steps {args.steps} (use --no-extend to skip)")
    config = config_from_args(args, tuple(range(args.seed_base, args.seed_base + args.seeds)))
    out = _out_dir(args.out)
    curve = run_curve(config, steps=args.steps, extend_at=extend_at, eval_every=args.eval_every,
                      eval_targets=args.eval_targets, progress=Progress("curve", not args.quiet))
    csv_path = os.path.join(out, "curve.csv")
    curve.write_csv(csv_path)
    written = [csv_path]
    if not args.no_plot:
        from .plots import plot_curve

        png = os.path.join(out, "curve.png")
        sigma_out = config.schedules.sigma_out
        plot_curve(curve, png, title=f"{os.path.basename(config.arm)}: positioning error, {len(curve.seeds)} seed(s), "
                                     f"σ' {sigma_out.initial:g} → {sigma_out.final:g}")
        written.append(png)
    print(curve.summary())
    print("wrote " + ", ".join(written))
    return 0


def cmd_figures(args) -> int:
    from .experiments import figure_states
    from .plots import plot_figures

    config = config_from_args(args, (args.seed,))
    out = _out_dir(args.out)
    states = figure_states(config, args.steps, delta=args.delta, progress=Progress("figures", not args.quiet))
    for path in plot_figures(states, out):
        print(f"wrote {path}")
    return 0


def cmd_bench(args) -> int:
    from .bench import run_bench

    run_bench(quick=args.quick)
    return 0


def main(argv: list[str] | None = None) -> int:
    from .config import ConfigError
    from .robot import RobotModelError

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return EXIT_USAGE
        return args.run(args)
    except (UsageError, ConfigError, RobotModelError) as exc:
        print(f"vmc: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except (ValueError, RuntimeError) as exc:  # ExperimentError, DivergenceError, no matplotlib, ...
        if os.environ.get("VMC_DEBUG"):
            raise
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"vmc: error: {first} (VMC_DEBUG=1 shows the traceback)", file=sys.stderr)
        return EXIT_USAGE if isinstance(exc, ValueError) else 1
    except KeyboardInterrupt:
        print("vmc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
