"""Command line of the visualiser.

    python -m app [--host 127.0.0.1] [--port 8080] [--robot arm3|arm5|ur5|panda|...] [--seed 0] [--run]
                  [--speed demo|max|STEPS] [--urdf PATH --ee-link NAME] [--config FILE] [--auto-scene]
                  [--package-path DIR] [--maps DIR] [--token TEXT | --no-token | --view-only]
                  [--record FILE] [--no-shadows]

`--urdf` (with `--ee-link`) and/or `--config` add a custom robot to the robot dropdown and start
with it, named after the robot (its URDF's name, else its file's or folder's) and where it came
from, "kuka (--urdf)", so that it never takes a gallery arm's place; `--auto-scene` derives its
work space, cameras and extension from its reach. Who may act (app/audience.py): on 127.0.0.1
every tab; with `--host 0.0.0.0` only the tabs that enter the control token printed at start
(`--token TEXT` chooses it, `--no-token` lets every tab act, `--view-only` none). A bad value is
one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from xml.etree import ElementTree

from vmc.core.checks import first_line
from vmc.world.gallery import NAMES as GALLERY_NAMES
from vmc.world.meshes import PACKAGE_PATH_ENV

from .audience import check_token, new_token
from .commands.network import SEED_MAX
from .commands.run import DEMO_SPEED
from .server import LOCAL_HOSTS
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
    parser.add_argument("--speed", default="demo", metavar="demo|max|STEPS",
                        help="learning steps per second: demo (about 180, the book's 10 000 steps in a minute; the "
                             "default), max (as fast as the learner goes) or a number")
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
    who = parser.add_argument_group("who may act (docs/app.md, \"Presenter and audience\")")
    who.add_argument("--token", default=None, metavar="TEXT",
                     help="a control token: only the tabs that enter it control, every other tab watches "
                          "(the default with a --host other than 127.0.0.1: a random one, printed at start)")
    who.add_argument("--no-token", action="store_true",
                     help="every tab controls, also with --host 0.0.0.0 (a warning says what visitors can do)")
    who.add_argument("--view-only", action="store_true",
                     help="nobody controls: every tab watches, every control is disabled and refused by the server")
    parser.add_argument("--record", default=None, metavar="FILE",
                        help="record the 3-D scene from the start into FILE (.viser for viser's player, .html for a "
                             "standalone page), written when the app quits: it replays in a browser, no Python needed")
    parser.add_argument("--no-shadows", dest="shadows", action="store_false",
                        help="start without shadows in the 3-D scene (a browser without a GPU then draws "
                             "1.7 times as many frames per second; the panel's Shadows checkbox toggles them)")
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
    try:
        args.speed = parse_speed(args.speed)
    except ValueError as exc:
        parser.error(f"--speed: {exc}")
    if sum((args.token is not None, args.no_token, args.view_only)) > 1:
        parser.error("--token, --no-token and --view-only exclude each other: give one")
    if args.token is not None:
        try:
            check_token(args.token)
        except ValueError as exc:
            parser.error(f"--token: {exc}")
    elif not (args.no_token or args.view_only or args.host in LOCAL_HOSTS):
        args.token = new_token()  # open to the network: only the tabs with the printed token control
    if args.record is not None:
        folder = os.path.dirname(os.path.abspath(args.record))
        if os.path.isdir(args.record) or not os.path.isdir(folder):
            parser.error(f"--record {args.record}: not a file in an existing folder")
    return args


def parse_speed(text: str) -> float | None:
    """--speed: "demo" (DEMO_SPEED), "max" (None: as fast as it goes) or steps per second > 0."""
    if text == "demo":
        return DEMO_SPEED
    if text == "max":
        return None
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"demo, max or a number of steps per second, got {text!r}") from None
    if not 0 < value < float("inf"):
        raise ValueError(f"a number of steps per second > 0, got {text}")
    return value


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
    return robot_label(config, source or "--urdf"), config


GENERIC_NAMES = {"", "model", "robot", "urdf", "urdfs", "robots", "arm", "my_robot", "untitled"}


def robot_label(config, source: str) -> str:
    """The Robot list's name of a robot from the command line: its URDF's <robot name>, else its file's,
    else its folder's (the first that says something: a KUKA's "model" is no name), and where it came
    from — "kuka (--urdf)", "slider (slider.toml)" — so it never takes a bundled or gallery arm's
    place in the list, even when it is called "panda"."""
    path = Path(str(config.arm))
    candidates = []
    if path.suffix.lower() == ".urdf" and path.is_file():
        try:  # the file was checked already (vmc.world.urdf); only its root's name is read here
            candidates.append(ElementTree.parse(path).getroot().get("name") or "")
        except (ElementTree.ParseError, OSError):
            pass
    candidates += [path.stem] + [folder.name for folder in list(path.parents)[:3]]
    name = next((c.strip() for c in candidates if c.strip().lower() not in GENERIC_NAMES), path.stem)
    return f"{name} ({source})"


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
          maps_dir=args.maps, view_only=args.view_only, shadows=args.shadows, speed=args.speed, token=args.token,
          record=args.record)


def _bundled(name: str):
    from vmc import Config

    return Config(arm=name)


if __name__ == "__main__":
    main()
