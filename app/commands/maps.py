"""Save map and Load map: the current network to a file, or a saved network in its place.

The paths come checked from the panel (inside the maps folder, app/tabs/maps.py). A loaded map
must have been learned with one of this app's robots: its header could name any path, which Reset
would then read.
"""

from __future__ import annotations

import os
from pathlib import Path

from vmc import Config, Learner
from vmc.io.maps import MapFileError, load_learner, map_networks, save_learner

from ..guard import bounded


class MapCommands:
    """Saving and loading maps (a part of `app.session.Session`)."""

    def save_map(self, path: str | os.PathLike) -> Path:
        """Save the current network to `path` (a checked path inside the maps folder; see Panel)."""
        with self._exclusive():  # the state of this very step, not the mirror's last
            written = save_learner(self.learner, path)
            self._message = f"saved map {written.name} (step {self.learner.t})"
        return written

    def load_map(self, path: str | os.PathLike) -> Learner:
        """Replace the network by the one saved at `path`; MapFileError (one line) changes nothing."""
        # The app shows and trains one network: of a map of several (one per seed, e.g. from
        # `vmc curve --save-final`), the first, going on exactly as it would have in the whole.
        learner = load_learner(path, network=0)  # slow part (about 0.3 s), outside the lock
        total = map_networks(path)
        seed = int(learner.config.seeds[0])
        with self._exclusive():
            robot = self._robot_for(learner.config)
            self._schedules = learner.config.schedules
            self._install(learner, robot, seed)
            self._message = f"loaded map {Path(path).name}: step {learner.t}, {robot}, seed {seed}" + (
                f" (the first of its {total} networks)" if total > 1 else "")
        return learner

    def _robot_for(self, config: Config) -> str:
        """The robot entry of a loaded configuration's arm; a new entry if it is none of them (lock held)."""
        def same(a, b) -> bool:
            a, b = str(a), str(b)
            return a == b or (os.path.isfile(a) and os.path.isfile(b) and os.path.samefile(a, b))

        for name, base in self._robots.items():
            if same(base.arm, config.arm) and base.ee_link == config.ee_link:
                return name
        # A map names only robots of this app: its header could name any path (e.g. /etc/passwd),
        # which Reset would then read and show to every visitor.
        raise MapFileError(f"the map was learned with arm {bounded(str(config.arm), 60)!r}, which is not one of "
                           f"this app's robots ({', '.join(self._robots)}); start the app with that arm (--urdf)")
