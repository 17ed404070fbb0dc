"""The world the learner acts in: the arm, the cameras, the work space. Ground truth.

Holds `urdf` (a URDF found, checked and read into a chain; rewritten when lengthened), `robot`
(the arm as arrays: batched forward kinematics, the lengthened last segment), `meshes` (a URDF's meshes and the visual model the app draws), `saved_arm` (a saved
map's arm without yourdfpy), `gallery` (well-known arms by name), `cameras` (pinhole cameras and
the stereo pair), `sensors` (what a real camera reports: pixels, centroids, noise), `workspace`
(the box of targets), `world` (the `World` the learner acts in: it only ever calls `look` and
`move`) and `scene` (checks that an arm, a box and two cameras fit together; the automatic scene).
Cameras that see (docs/cameras.md): `render_geometry` (the arm's visual geometry link by link, the
marker, the ground), `raycast` (the analytic shapes' rays, compiled with numba) and `render` (each
camera's picture, meshes through Embree), `detect` (a ball found in pixels), `rendered` (the
`RenderedSensor` and the `RenderedWorld` whose `look` and `move` answer from pictures).

Nothing here learns: positions in 3-D, segment lengths and camera poses serve evaluation, tests
and pictures. May import: vmc.core.
"""

from .cameras import BOOK_CAMERAS, PinholeCamera, StereoPair
from .robot import ArmModel, RobotModelError, robot_path
from .workspace import BOOK_LENGTH, WorkSpace
from .world import World

__all__ = ["ArmModel", "BOOK_CAMERAS", "BOOK_LENGTH", "PinholeCamera", "RobotModelError", "StereoPair",
           "WorkSpace", "World", "robot_path"]
