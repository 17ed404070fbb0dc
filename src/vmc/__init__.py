"""vmc: visuomotor coordination of a robot arm (Ritter, Martinetz & Schulten, 1992, ch. 11).

A 3-D Kohonen lattice in 4-D camera space whose nodes hold local linear maps (θ_r, A_r), trained
by the 8-step rule from two camera images and the joint angles the learner commanded.

The package is in layers, each importing only those below it (docs/architecture.md):

    vmc.cli          the `vmc` command
    vmc.experiments  training runs with a protocol: curves, variants, paths, pictures, benchmarks
    vmc.io           configuration files and saved maps
    vmc.model        the book's model: config, lattice, learner, compiled kernel, evaluation
    vmc.beyond       optional parts the learner composes: fast re-learning, rapid learning, neural gas
    vmc.world        ground truth: the arm, the cameras and sensors, the work space, the world
    vmc.core         errors and checks, limits, threads, schedules
"""

from .core import ConfigError, Schedule, Schedules
from .model import (Config, DivergenceError, InitConfig, Learner, Movement, Positioning, position,
                    positioning_error, winners)
from .world import BOOK_CAMERAS, ArmModel, PinholeCamera, RobotModelError, StereoPair, WorkSpace, World, robot_path

__all__ = [
    "ArmModel", "BOOK_CAMERAS", "Config", "ConfigError", "DivergenceError", "InitConfig", "Learner",
    "Movement", "PinholeCamera", "Positioning", "RobotModelError", "Schedule", "Schedules",
    "StereoPair", "WorkSpace", "World", "position", "positioning_error", "robot_path", "winners",
]
