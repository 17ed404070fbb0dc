"""Command line: `python -m app [--host 127.0.0.1] [--port 8080] [--robot arm3|arm5] [--seed 0] [--run]`."""

from __future__ import annotations

import argparse

from .session import ROBOTS


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m app", description="Live web visualiser of the vmc learner.")
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on (0.0.0.0 opens it to the network)")
    parser.add_argument("--port", type=int, default=8080, help="port (0 picks a free one; a busy one moves up)")
    parser.add_argument("--robot", choices=ROBOTS, default="arm3", help="which arm to learn")
    parser.add_argument("--seed", type=int, default=0, help="seed of the network (>= 0)")
    parser.add_argument("--run", action="store_true", help="start learning at once")
    args = parser.parse_args(argv)
    if args.seed < 0:
        parser.error(f"--seed must be >= 0, got {args.seed}")
    if not 0 <= args.port <= 65535:
        parser.error(f"--port must be in 0..65535, got {args.port}")
    return args


def main(argv=None) -> None:
    """Start the visualiser and serve until Ctrl-C."""
    from .server import serve

    args = parse_args(argv)
    serve(host=args.host, port=args.port, robot=args.robot, seed=args.seed, run=args.run)


if __name__ == "__main__":
    main()
