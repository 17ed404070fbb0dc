"""Beyond the book: optional parts the learner composes (docs/beyond-the-book.md).

Holds `relearn` (a sudden change noticed from the cameras alone, and fast re-learning after it),
`rapid` (rapid learning: schedules' head start, replays), `self_model` (its self-model: where the
cameras see the hand for any command, fitted from the arm's own moves, and the nodes moved onto
it), `chain` (that model's form: a serial chain seen by two pinhole cameras, and its fit),
`rapid_kernel` (the self-model's step compiled with numba, imported only where it is used),
`pose_memory` (rapid learning's earlier way to the poses) and `neural_gas` (the neural-gas input
map instead of the Kohonen lattice). Each is configured by a frozen
dataclass that `vmc.model.Config` holds, and each is handed what it needs by the learner: none
knows the learner.

May import: vmc.core and vmc.world.
"""

from .neural_gas import GasConfig
from .rapid import RapidConfig
from .relearn import RelearnConfig

__all__ = ["GasConfig", "RapidConfig", "RelearnConfig"]
