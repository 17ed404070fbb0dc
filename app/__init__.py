"""The live web visualiser of vmc: watch the arm learn, drag targets, extend the last segment.

`python -m app` starts a viser server on http://127.0.0.1:8080. Modules: `session` (the learner,
its lock and commands), `trainer` (the learner process that trains while running), `views` (what each camera sees, as 2-D drawings), `scene` (the 3-D
scene), `picture` (2-D pictures for the panel), `panel` (the GUI), `server` (wiring and the push
loop), `__main__` (the command line).
"""

from .server import App, serve
from .session import Session, Snapshot

__all__ = ["App", "Session", "Snapshot", "main", "serve"]


def main(argv=None) -> None:
    from .__main__ import main as _main

    _main(argv)
