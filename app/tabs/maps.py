"""The Maps tab: save the current network under a name, load a saved one, pick from the list.

Map names from the browser are plain file names, checked by `vmc.io.maps.safe_map_path` against
the maps folder: nothing a browser sends reads or writes anywhere else, and no message shows the
server's own path of that folder. The list is re-read every MAPS_PERIOD (maps saved elsewhere
appear too).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import viser

from vmc import ConfigError
from vmc.core.checks import first_line
from vmc.io.maps import MapFileError, list_maps, safe_map_path

NO_MAPS = "(no maps yet)"
MAPS_PERIOD = 2.0  # s between re-reading the maps folder


class MapsTab:
    """The map name, Save and Load, and the saved maps of the maps folder."""

    def __init__(self, panel, gui, maps_dir: str | os.PathLike):
        self.panel = panel
        self.maps_dir = Path(maps_dir)
        self._maps_time = 0.0
        c = panel.control
        self.map_name = c(gui.add_text("Map name", "my-map", hint="a plain file name, saved in the maps folder"))
        self.save_button = c(gui.add_button("Save map", icon=viser.Icon.DEVICE_FLOPPY,
                                            hint="Save the current network (every node's w, θ, A and the step) "
                                                 "under this name."))
        self.load_button = c(gui.add_button("Load map", icon=viser.Icon.FOLDER_OPEN,
                                            hint="Replace the network by the saved map of this name."))
        names = self._list_maps()
        self.map_list = c(gui.add_dropdown("Saved maps", names or (NO_MAPS,),
                                           hint="The maps in the maps folder: picking one fills in its name."))
        panel.on_click(self.save_button, lambda _: self.save_map(self.map_name.value))
        panel.on_click(self.load_button, lambda _: (panel.reach.stop_reaching(), self.load_map(self.map_name.value)))
        panel.on_update(self.map_list, lambda e: self._pick_map(e.target.value))

    def _hide_folder(self, message: str) -> str:
        """A message without the server's own path of the maps folder (visitors need not see it)."""
        for root in {str(self.maps_dir.resolve()), str(self.maps_dir)}:
            message = message.replace(root + os.sep, "").replace(root, "maps folder")
        return message

    def _with_map(self, name, command):
        """`command(path)` for map `name` (a plain file name) inside the maps folder; a bad name or
        file becomes one line in the message line (and None), and changes nothing."""
        try:
            result = command(safe_map_path(self.maps_dir, name))
        except (MapFileError, ConfigError, ValueError, OSError) as exc:
            self.panel.error = self._hide_folder(first_line(exc))
            return None
        self.panel.error = ""
        return result

    def save_map(self, name):
        """Save the current network as `name` in the maps folder (created when first needed)."""
        def save(path: Path) -> Path:
            self.maps_dir.mkdir(parents=True, exist_ok=True)
            return self.panel.session.save_map(path)

        written = self._with_map(name, save)
        if written is not None:
            self._refresh_maps(select=written.name)
        return written

    def load_map(self, name):
        """Load map `name` from the maps folder; a bad name or file is one line and changes nothing."""
        return self._with_map(name, self.panel.session.load_map)

    def _pick_map(self, name: str) -> None:
        if not self.panel.syncing and name != NO_MAPS:
            self.map_name.value = name

    def _list_maps(self) -> tuple[str, ...]:
        try:
            return tuple(list_maps(self.maps_dir))
        except OSError:
            return ()

    def _refresh_maps(self, select: str | None = None) -> None:
        names = self._list_maps() or (NO_MAPS,)
        self._maps_time = time.monotonic()
        if names == tuple(self.map_list.options) and (select is None or self.map_list.value == select):
            return
        with self.panel.showing_values():
            self.map_list.options = names
            if select in names:
                self.map_list.value = select

    def show(self, snap) -> None:
        if time.monotonic() - self._maps_time >= MAPS_PERIOD:
            self._refresh_maps()
