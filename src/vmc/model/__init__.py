"""The book's model: a lattice of local linear maps trained by the 8-step rule (docs/model.md).

Holds `lattice` (node coordinates and the neighbourhood function), `config` (one validated
configuration), `initial` (the networks' initial state and the camera-space metric), `learner`
(K networks in lockstep, the 8 steps in the model's order, positioning with k corrections),
`guards` (what the cameras cannot teach, or what diverged, kept out of learning), `kernel` (the
same rule compiled with numba: imported only where it is used, since numba is an optional
extra), `redundant` (the learned null space of a redundant arm), `evaluation` (the positioning
error) and `reference` (a plain NumPy implementation, the speed yardstick of `vmc bench`).

May import: vmc.core, vmc.world and vmc.beyond.
"""

from .config import Config, InitConfig
from .evaluation import positioning_error
from .learner import DivergenceError, Learner, Movement, Positioning, position, winners

__all__ = ["Config", "DivergenceError", "InitConfig", "Learner", "Movement", "Positioning", "position",
           "positioning_error", "winners"]
