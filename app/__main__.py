"""Command line of the visualiser.

    python -m app [--host 127.0.0.1] [--port 8080] [--robot arm3|arm5|ur5|panda|...] [--seed 0] [--run]
                  [--urdf PATH --ee-link NAME] [--config FILE] [--auto-scene] [--package-path DIR]
                  [--maps DIR] [--view-only] [--no-shadows]

`--urdf` (with `--ee-link`) and/or `--config` add a custom robot to the robot dropdown and start
with it; `--auto-scene` derives its work space and cameras from its reach. A bad value is one line
on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from vmc.core.checks import first_line
from vmc.world.gallery import NAMES as GALLERY_NAMES
from vmc.world.meshes import PACKAGE_PATH_ENV

from .commands.network import SEED_MAX
from .state import ROBOTS

PROG = "python -m app"


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (`python -m app: error: ...`, status 2), without the usage
    block above it (as `vmc`'s own parser: the usage is `--help`'s)."""

    def error(self, message):
        print(f"{self.prog}: error: {message} (see '{self.prog} --help')", file=sys.stderr)
        sys.exit(2)


def parse_args(argv=None) -> argparse.Namespace:
    parser = _Parser(prog=PROG, description="Live web visualiser of the vmc learner.")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (0.0.0.0 opens it to the network: see --view-only)")
    parser.add_argument("--port", type=int, default=8080, help="port (0 picks a free one; a busy one moves up)")
    parser.add_argument("--robot", default=None, metavar="NAME",
                        help="which arm to start with: arm3, arm5 (bundled) or a gallery arm (vmc robots lists them: "
                             "ur5, panda, xarm7, ...); default arm3, or the custom robot if given")
    parser.add_argument("--seed", type=int, default=0, help=f"seed of the network (0..{SEED_MAX})")
    parser.add_argument("--run", action="store_true", help="start learning at once")
    robot = parser.add_argument_group("any robot (docs/any-robot.md)")
    robot.add_argument("--urdf", default=None, metavar="PATH",
                       help="a URDF of a serial chain: an extra entry in the robot dropdown, started with")
    robot.add_argument("--ee-link", default=None, metavar="NAME",
                       help="the end-effector link of --urdf (default end_effector)")
    robot.add_argument("--config", default=None, metavar="FILE",
                       help="a TOML file with the arm, scene, lattice and schedules (examples/*.toml); "
                            "--urdf/--ee-link override its arm")
    robot.add_argument("--auto-scene", action="store_true",
                       help="derive the work space and the cameras from the custom arm's reach")
    robot.add_argument("--package-path", action="append", default=[], metavar="DIR",
                       help="also look for meshes (package://NAME/... or relative paths) in DIR; repeatable "
                            "(added to $VMC_PACKAGE_PATH; the URDF's folder and those above it come first)")
    parser.add_argument("--maps", default="maps", metavar="DIR",
                        help="the folder Save and Load use (created when first needed; default ./maps); "
                             "the page can name files in it, nothing else")
    parser.add_argument("--view-only", action="store_true",
                        help="visitors only watch: every control is disabled and refused by the server")
    parser.add_argument("--no-shadows", dest="shadows", action="store_false",
                        help="start without shadows in the 3-D scene (a browser without a GPU then draws "
                             "nearly twice as many frames per second; the panel's Shadows checkbox toggles them)")
    args = parser.parse_args(argv)
    if not 0 <= args.seed <= SEED_MAX:
        parser.error(f"--seed must be in 0..{SEED_MAX}, got {args.seed}")
    if not 0 <= args.port <= 65535:
        parser.error(f"--port must be in 0..65535, got {args.port}")
    if args.ee_link is not None and args.urdf is None and args.config is None:
        parser.error("--ee-link needs --urdf (or --config)")
    if args.auto_scene and args.urdf is None and args.config is None:
        parser.error("--auto-scene needs --urdf or --config")
    if args.robot is not None and args.robot not in ROBOTS and args.robot not in GALLERY_NAMES:
        parser.error(f"argument --robot: unknown robot {args.robot!r} (choose from {', '.join(ROBOTS + GALLERY_NAMES)})")
    for folder in args.package_path:
        if not os.path.isdir(folder):
            parser.error(f"--package-path {folder} is not a folder")
    if os.path.exists(args.maps) and not os.path.isdir(args.maps):
        parser.error(f"--maps {args.maps} is not a folder")
    return args


def custom_robot(args) -> tuple[str, object] | None:
    """(name, Config) of the robot --urdf / --config describe, checked; None if neither is given.

    Raises vmc.ConfigError or RobotModelError (ValueErrors) with one line naming the problem.
    """
    from vmc import Config
    from vmc.io.config_file import FLAG_NAMES, check_config, merge_with_file, with_auto_scene

    if args.urdf is None and args.config is None:
        return None
    overrides = {}
    if args.urdf is not None:
        overrides["arm"] = args.urdf
        overrides["ee_link"] = args.ee_link or "end_effector"
    elif args.ee_link is not None:
        overrides["ee_link"] = args.ee_link
    if args.config is not None:
        config = merge_with_file(args.config, overrides, auto=True if args.auto_scene else None, seeds=(args.seed,))
        source = Path(args.config).name
    else:
        config = Config(arm=args.urdf, ee_link=overrides["ee_link"], seeds=(args.seed,))
        if args.auto_scene:
            config = with_auto_scene(config)
            check_config(config, "--auto-scene", reach=False, names=FLAG_NAMES)
        else:
            check_config(config, f"arm {os.path.basename(args.urdf)}", names=FLAG_NAMES)
        source = None
    name = Path(str(config.arm)).stem
    if name in ROBOTS:  # a config file for a bundled arm: keep both entries apart
        name = f"{name} ({source or 'custom'})"
    return name, config


def gallery_robot(args) -> tuple[str, object] | None:
    """(name, Config) of a gallery arm given with --robot, its auto scene derived and checked; else None."""
    if args.robot is None or args.robot in ROBOTS:
        return None
    from vmc.io.config_file import gallery_config as config_for

    return args.robot, config_for(args.robot, seeds=(args.seed,))


def check_drawing(config) -> None:
    """Raise RobotModelError (one line) if the arm of `config` cannot be drawn (a mesh file that is not
    a mesh); its meshes stay cached for the scene, which also says which ones are missing."""
    from vmc.world.meshes import visual_model
    from vmc.world.robot import ArmModel

    visual_model(ArmModel.from_urdf(config.arm, config.ee_link), warn=lambda line: None)


def main(argv=None) -> None:
    """Start the visualiser and serve until Ctrl-C."""
    from vmc.core.threads import one_blas_thread

    from .server import serve

    one_blas_thread()  # the learner's small matrices: extra BLAS threads only cost
    args = parse_args(argv)
    if args.package_path:
        os.environ[PACKAGE_PATH_ENV] = os.pathsep.join([*args.package_path, *filter(None, [os.environ.get(PACKAGE_PATH_ENV)])])
    try:
        custom = custom_robot(args)
        gallery = gallery_robot(args)
        robots = dict(r for r in (custom, gallery) if r) or None
        robot = args.robot or (custom[0] if custom else "arm3")
        check_drawing(robots[robot] if robots and robot in robots else _bundled(robot))
    except (ValueError, OSError) as exc:  # ConfigError and RobotModelError are ValueErrors
        print(f"{PROG}: error: {first_line(exc)}", file=sys.stderr)
        raise SystemExit(2) from None
    from .guard import bind_problem

    problem = bind_problem(args.host, args.port)  # viser reads every bind error as "port busy" and hangs
    if problem:
        print(f"{PROG}: error: {problem}", file=sys.stderr)
        raise SystemExit(2)
    serve(host=args.host, port=args.port, robot=robot, seed=args.seed, run=args.run, robots=robots,
          maps_dir=args.maps, view_only=args.view_only, shadows=args.shadows)


def _bundled(name: str):
    from vmc import Config

    return Config(arm=name)


if __name__ == "__main__":
    main()
