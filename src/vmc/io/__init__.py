"""Input and output: configuration files and saved maps, each refused in one line when bad.

Holds `config_file` (a TOML file to a `Config` and back, every field checked; the gallery arms'
configurations) and `maps` (a trained learner in one `.npz` file and back, bit for bit, written
atomically; a truncated, corrupted, foreign or newer file is refused and changes nothing).

May import: vmc.core, vmc.world, vmc.beyond and vmc.model.
"""

from .maps import MapFileError, load_learner, save_learner

__all__ = ["MapFileError", "load_learner", "save_learner"]
