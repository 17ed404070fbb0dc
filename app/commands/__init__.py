"""The session's commands, one file per family, each named for what the page calls it:

- `run.py`: Run, Pause, Step and the speed;
- `network.py`: Reset (a robot and seed), Reproduce the book, the options of the next network;
- `schedules.py`: new schedule values and t_max for the running learner;
- `arm.py`: Extend last segment and Restore segment;
- `cameras.py`: Nudge camera 2 and Restore cameras;
- `maps.py`: Save map and Load map;
- `reach.py`: a reach target (and Learn while reaching), Trace the diagonal.

Each family is a mixin of `app.session.Session`, which holds what they share (set in its
`__init__`): the learner, the lock (`_lock`; `_exclusive()` also stops and takes back the
learner process's run, for commands that change the learner), the driver of the plan, the
schedules and options, and the message line. A command takes the lock briefly and is safe to call
from any thread.
"""
