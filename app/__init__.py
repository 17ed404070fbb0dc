"""The live web visualiser of vmc: watch the arm learn, drag targets, extend the last segment.

`python -m app` starts a viser server on http://127.0.0.1:8080. Modules: `session` (the learner,
its lock and snapshot), `commands/` (the session's commands, a file per family: run, network,
schedules, arm, cameras, maps, reach), `learning` (the session's thread and the hooks of its
training), `learner_link` (the session's line to the learner process), `trainer` (the learner
process that trains while running), `state` (what the session shows), `views` (what each camera
sees, as 2-D drawings), `scene` (the 3-D scene), `framing` (where the view goes), `pages` (each
browser tab: its panel width and framed view), `picture` (2-D pictures for the panel),
`error_plot` and `curve_files` (the live plot and its downloads), `words` (numbers in words),
`panel` (the GUI: the fixed top and the tabs of `tabs/`, a file each), `audience` (presenter and
audience: who may act), `recording` (a replay of the scene), `guard` (every client message
checked), `outgoing` (every number sent finite), `server` (wiring and the push loop), `__main__`
(the command line).
"""

__all__ = ["App", "Session", "Snapshot", "main", "serve"]


def __getattr__(name: str):
    # Imported on first use, so that the learner process (`python -m app.trainer`) loads no viser.
    if name in ("App", "serve"):
        from . import server

        return getattr(server, name)
    if name in ("Session", "Snapshot"):
        from . import session

        return getattr(session, name)
    raise AttributeError(f"module 'app' has no attribute {name!r}")


def main(argv=None) -> None:
    from .__main__ import main as _main

    _main(argv)
