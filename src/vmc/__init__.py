"""vmc: visuomotor coordination of a robot arm (Ritter, Martinetz & Schulten, 1992, ch. 11).

A 3-D Kohonen lattice in 4-D camera space whose nodes hold local linear maps (θ_r, A_r), trained
by the 8-step rule from two camera images and the joint angles the learner commanded.
"""

from .cameras import BOOK_CAMERAS, PinholeCamera, StereoPair
from .config import Config, ConfigError, InitConfig, Schedule, Schedules, WorkSpace
from .evaluation import positioning_error
from .learner import DivergenceError, Learner, Movement, Positioning, position, winners
from .robot import ArmModel, RobotModelError, robot_path
from .world import World

__all__ = [
    "ArmModel", "BOOK_CAMERAS", "Config", "ConfigError", "DivergenceError", "InitConfig", "Learner",
    "Movement", "PinholeCamera", "Positioning", "RobotModelError", "Schedule", "Schedules",
    "StereoPair", "WorkSpace", "World", "position", "positioning_error", "robot_path", "winners",
]
