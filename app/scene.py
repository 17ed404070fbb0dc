"""The 3-D scene: the arm (drawn from its URDF's meshes), work space, ground, target and end effector, cameras.

Each camera is a frustum at its true pose, labelled, whose image plane shows that camera's view
of the lattice (`views.py`), scaled up so that it is legible: every drawn point lies on the ray
from the camera's aperture through its image point, at the depth of the frustum's image plane.
The image planes are faintly tinted glass, so they never hide the work space, the arm or the
target behind them. A nudged camera leaves a faint frustum where it was; a reach has a label
above its target (winner node, distance left, inside or outside the work space). An extended
last segment is drawn as an orange rod from where the end effector was to where it is now, on
any robot (a real robot's meshes do not stretch: its end-effector frame only moves out).
Labels sit where the arm does not go: a camera's at the outer top corner of its image plane, the
work space's at a bottom corner of the box far from the arm's base. `framed_points` are what the
first view and "Fit the view" show (app/framing.py): the arm as drawn, the box, the cameras and
their image planes. All updates go through `Scene.update(snapshot, ...)`, called from the one push loop.
"""

from __future__ import annotations

import sys
import warnings

import numpy as np
import viser
import viser.transforms as vtf
from viser.extras import ViserUrdf

from vmc import WorkSpace
from vmc.world.workspace import BOOK_LENGTH  # other scenes scale the drawing by their length / the book's
from vmc.world.meshes import visual_model
from vmc.world.scene import random_poses

from .framing import VIEW_DIRECTION, best_direction, box_corners
from .views import FINAL, GROSS, TARGET, Drawing, ViewBuilder, ViewFrame
from .words import error_text

PLANE_HALF_WIDTH = 0.2  # world size of a drawn image plane (half its width), for legibility
NODE_SIZE = 0.0045  # world size of a lattice node on an image plane
CAMERA_COLORS = ((200, 60, 60), (60, 120, 200))
GHOST_COLOR = (175, 175, 175)  # a nudged camera's old pose
PLANE_TINT, PLANE_OPACITY = (235, 238, 245), 0.35  # the image planes: see-through, still a backdrop
EXTENSION_COLOR = (255, 130, 0)  # the rod of an extended last segment


DRAW_LIMIT = 1e6  # length units: an arm reaching farther than this is not drawn (nor sent: float32)


class NotDrawn(ValueError):
    """A state the scene does not draw (said in one line in the page, no traceback): an arm whose
    geometry is not finite or lies beyond DRAW_LIMIT."""


def drawable(points) -> bool:
    """True if every coordinate is finite and within DRAW_LIMIT (a marker is hidden otherwise)."""
    with np.errstate(invalid="ignore"):
        return bool(np.all(np.abs(np.asarray(points, float)) <= DRAW_LIMIT))


def drawable_arm_problem(arm) -> str | None:
    """Why `arm` cannot be drawn (its end effector at the neutral pose, its tool frame not finite or
    beyond DRAW_LIMIT), or None."""
    with np.errstate(all="ignore"):
        tip = np.asarray(arm.tip, float)[:3, 3]
        end = np.asarray(arm.forward(np.clip(0.0, arm.lower, arm.upper)), float)
    for what, x in (("its tool frame", tip), ("its end effector", end)):
        if not drawable(x):
            extension = getattr(arm, "extension", 0.0)
            how = f" (last segment extended by {extension:g})" if extension else ""
            return (f"the arm is not drawn: {what} lies at {np.array2string(x, precision=3)}{how}, "
                    f"not within {DRAW_LIMIT:g} of the origin")
    return None


def box_edges(low, high) -> np.ndarray:
    """The 12 edges (12, 2, 3) of an axis-aligned box: a clean wireframe."""
    return WorkSpace(tuple(low), tuple(high)).edges()




class CameraPlane:
    """Where a camera's 2-D view is drawn in 3-D: camera-local points on the frustum's image plane."""

    def __init__(self, frame: ViewFrame, half_width: float = PLANE_HALF_WIDTH):
        self.frame = frame
        self.depth = half_width * frame.focal_length / frame.half_width

    @property
    def frustum_scale(self) -> float:
        # viser sizes a frustum by volume: depth = scale * cbrt(3 / (tan_x * tan_y)).
        tx, ty = self.frame.half_width / self.frame.focal_length, self.frame.half_height / self.frame.focal_length
        return self.depth * float(np.cbrt(tx * ty / 3.0))

    def corners(self) -> np.ndarray:
        """The image plane's four corners (4, 3), camera-local, at the frustum's depth."""
        k = self.depth / self.frame.focal_length
        hx, hy = self.frame.half_width * k, self.frame.half_height * k
        return np.array([[-hx, -hy, self.depth], [hx, -hy, self.depth], [hx, hy, self.depth],
                         [-hx, hy, self.depth]], np.float32)

    def lift(self, uv: np.ndarray) -> np.ndarray:
        """Image points (..., 2) -> camera-local (OpenCV: x right, y down) points (..., 3), just beyond the plane."""
        d = self.depth * 1.004  # in front of the frustum's image, as seen from the scene
        k = d / self.frame.focal_length
        uv = np.asarray(uv, dtype=np.float32)
        return np.stack([uv[..., 0] * k, -uv[..., 1] * k, np.full(uv.shape[:-1], d, np.float32)], -1)


class Scene:
    """Owns every 3-D scene node; `update` redraws from a snapshot.

    The frustums, their image planes and the work-space box follow the snapshot's world: a nudged
    camera, or a loaded map (or another robot) with its own work space, cameras, lattice shape or
    input map, re-poses them in place (`set_world`).
    """

    def __init__(self, server: viser.ViserServer, world, lattice_shape, workspace, input_map: str = "lattice"):
        self.server = server
        self.urdf: ViserUrdf | None = None
        self.urdf_model = None  # the yourdfpy.URDF of the arm shown (its kinematic model)
        self.arm = self.visual = None  # the vmc.ArmModel shown, and the yourdfpy.URDF with its meshes
        self.arm_warnings: list[str] = []  # missing meshes and their fallbacks (also on stderr)
        self.arm_version = -1
        scene = server.scene
        scene.set_up_direction("+z")
        scene.add_grid("/ground", width=2.0, height=2.0, cell_size=0.1, section_size=0.5,
                       cell_color=(215, 215, 215), section_color=(170, 170, 170))
        self.box = scene.add_line_segments("/workspace", box_edges(workspace.low, workspace.high), (90, 90, 90),
                                           thickness=2.0, thickness_units="screen")
        # Labels are hidden where something stands in front of them: never drawn over the arm.
        self.box_label = scene.add_label("/workspace/label", "work space", position=box_label_position(workspace),
                                         font_screen_scale=0.8, anchor="top-right", depth_test=True)
        self.target = scene.add_icosphere("/target", radius=0.012, color=TARGET, visible=False)
        self.gross = scene.add_icosphere("/gross", radius=0.009, color=GROSS, visible=False)
        self.final = scene.add_icosphere("/final", radius=0.009, color=FINAL, visible=False)
        self.moves = scene.add_line_segments("/moves", np.zeros((1, 2, 3), np.float32), (120, 120, 120),
                                             thickness=1.5, thickness_units="screen", visible=False)
        # "Trace the diagonal": the path's targets and where the end effector went along it.
        self.path_targets = scene.add_line_segments("/path/targets", np.zeros((1, 2, 3), np.float32), (150, 150, 150),
                                                    thickness=1.5, thickness_units="screen", visible=False)
        self.path = scene.add_line_segments("/path/reached", np.zeros((1, 2, 3), np.float32), (150, 40, 170),
                                            thickness=3.0, thickness_units="screen", visible=False)
        self.reach_label = scene.add_label("/reach_label", "", position=(0.0, 0.0, 0.0), visible=False,
                                           font_screen_scale=0.85, anchor="bottom-center")
        # While recording: where the run is, for a replay (which holds the scene but not the panel).
        self.caption = scene.add_label("/caption", "", position=caption_position(workspace), visible=False,
                                       font_screen_scale=1.1, anchor="bottom-center")
        self.extension = scene.add_line_segments("/extension", np.zeros((1, 2, 3), np.float32), EXTENSION_COLOR,
                                                 thickness=7.0, thickness_units="screen", visible=False)
        self.world_key = None
        self.view_direction = VIEW_DIRECTION  # where the framed view looks from (`_choose_direction`)
        self._direction_key = None
        self.home_cameras = world.cameras  # where the cameras were before any nudge
        self._setup(world.cameras, workspace, lattice_shape, input_map)
        self._add_cameras(world.cameras)

    def _setup(self, cameras, workspace, lattice_shape, input_map) -> None:
        self.world_key = (cameras, workspace, tuple(lattice_shape), input_map)
        self.scale = workspace.length / BOOK_LENGTH
        self.views = ViewBuilder(cameras, workspace, lattice_shape, edges=input_map == "lattice")
        self.planes = [CameraPlane(f, PLANE_HALF_WIDTH * self.scale) for f in self.views.frames]

    def set_world(self, cameras, workspace, lattice_shape, input_map: str = "lattice") -> None:
        """Follow the world: re-pose the frustums, resize their image planes, redraw the box."""
        old = self.world_key
        self._setup(cameras, workspace, lattice_shape, input_map)
        if old is None or old[1] != workspace:
            self.box.points = box_edges(workspace.low, workspace.high).astype(np.float32)
            self.box_label.position = box_label_position(workspace)
            self.caption.position = caption_position(workspace)
        for frustum, cam, plane, handles in zip(self.frustums, cameras.cameras, self.planes,
                                                zip(self.nodes, self.highlights)):
            T = cam.T_world_camera_opencv
            frustum.fov, frustum.aspect, frustum.scale = plane.frame.fov, plane.frame.aspect, plane.frustum_scale
            frustum.wxyz, frustum.position = vtf.SO3.from_matrix(T[:3, :3]).wxyz, T[:3, 3]
            handles[0].point_size = NODE_SIZE * self.scale
            handles[1].point_size = 2.5 * NODE_SIZE * self.scale
        for backdrop, plane, label, cam in zip(self.backdrops, self.planes, self.camera_labels, cameras.cameras):
            backdrop.vertices = plane.corners()
            label.position = camera_label_position(cam, plane, workspace)
        self._show_ghosts(cameras)

    def _show_ghosts(self, cameras) -> None:
        """A faint frustum at each camera's pose before it was nudged (none while it is home)."""
        for ghost, home, now, plane in zip(self.ghosts, self.home_cameras.cameras, cameras.cameras, self.planes):
            moved = home != now
            ghost.visible = moved
            if moved:
                T = home.T_world_camera_opencv
                ghost.fov, ghost.aspect, ghost.scale = plane.frame.fov, plane.frame.aspect, plane.frustum_scale
                ghost.wxyz, ghost.position = vtf.SO3.from_matrix(T[:3, :3]).wxyz, T[:3, 3]

    def framed_points(self) -> np.ndarray:
        """(N, 3) what a view must show: the work space's corners, the arm as drawn now (its meshes'
        bounding box), its base, each camera and the corners of its image plane."""
        workspace, cameras = self.world_key[1], self.world_key[0]
        points = [box_corners(workspace.low, workspace.high), np.zeros((1, 3))]
        if self.visual is not None:
            try:
                low, high = np.asarray(self.visual.scene.bounds, float)
                points.append(box_corners(low, high))
            except Exception:  # no meshes, or bounds trimesh cannot tell: the box and cameras alone
                pass
        for cam, plane in zip(cameras.cameras, self.planes):
            T = cam.T_world_camera_opencv
            points += [plane.corners() @ T[:3, :3].T + T[:3, 3], T[None, :3, 3]]
        return np.concatenate(points)

    def _add_cameras(self, cameras) -> None:
        self.frustums, self.segments, self.nodes, self.highlights = [], [], [], []
        self.backdrops, self.ghosts, self.camera_labels = [], [], []
        for i, (cam, plane) in enumerate(zip(cameras.cameras, self.planes)):
            T = cam.T_world_camera_opencv
            name = f"/camera{i + 1}"
            self.ghosts.append(self.server.scene.add_camera_frustum(
                f"/camera{i + 1}_before", fov=plane.frame.fov, aspect=plane.frame.aspect, scale=plane.frustum_scale,
                thickness=1.0, thickness_units="screen", color=GHOST_COLOR, visible=False,
                wxyz=vtf.SO3.from_matrix(T[:3, :3]).wxyz, position=T[:3, 3], cast_shadow=False, receive_shadow=False))
            self.frustums.append(self.server.scene.add_camera_frustum(
                name, fov=plane.frame.fov, aspect=plane.frame.aspect, scale=plane.frustum_scale,
                thickness=2.0, thickness_units="screen", color=CAMERA_COLORS[i],
                wxyz=vtf.SO3.from_matrix(T[:3, :3]).wxyz, position=T[:3, 3], cast_shadow=False, receive_shadow=False))
            self.backdrops.append(self.server.scene.add_mesh_simple(
                f"{name}/backdrop", plane.corners(), np.array([[0, 1, 2], [0, 2, 3]]), color=PLANE_TINT,
                opacity=PLANE_OPACITY, side="double", cast_shadow=False, receive_shadow=False, flat_shading=True))
            self.camera_labels.append(self.server.scene.add_label(
                f"/camera{i + 1}_label", f"camera {i + 1}", position=camera_label_position(cam, plane, self.world_key[1]),
                font_screen_scale=0.9, anchor="bottom-center", depth_test=True))
            self.segments.append(self.server.scene.add_line_segments(
                f"{name}/view", np.zeros((1, 2, 3), np.float32), (0, 0, 0), thickness=1.2, thickness_units="screen"))
            self.nodes.append(self.server.scene.add_point_cloud(
                f"{name}/nodes", np.zeros((1, 3), np.float32), (0, 0, 0), point_size=NODE_SIZE * self.scale,
                point_shape="circle", precision="float32", point_shading="flat"))
            self.highlights.append(self.server.scene.add_point_cloud(
                f"{name}/highlights", np.zeros((1, 3), np.float32), (0, 0, 0), point_size=2.5 * NODE_SIZE * self.scale,
                point_shape="circle", precision="float32", point_shading="flat"))

    # --- updates ------------------------------------------------------------------------------

    def set_arm(self, arm) -> None:
        """Show an arm (a vmc.ArmModel) drawn from its visual meshes (vmc.world.meshes: collision geometry
        or a sphere where a mesh is missing, one warning line each). Rebuilt whenever the arm
        changes: yourdfpy ignores a changed fixed-joint origin (a lengthened segment)."""
        problem = drawable_arm_problem(arm)
        visual = None if problem else visual_model(arm, warn=self._arm_warning)  # before removing the old one: it may raise
        if self.urdf is not None:
            # ViserUrdf.remove removes children twice, by design, and warns; warnings filters are
            # process-wide (not thread-safe), so remove each node that is still there instead.
            nodes = [*getattr(self.urdf, "_joint_frames", ()), *getattr(self.urdf, "_meshes", ())]
            if nodes and all(hasattr(n, "_impl") for n in nodes):
                for node in nodes:
                    if not node._impl.removed:
                        node.remove()
            else:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", UserWarning)
                    self.urdf.remove()
            self.urdf = None
        if problem:
            self.arm = self.visual = self.urdf_model = None
            raise NotDrawn(problem)
        self.urdf = ViserUrdf(self.server, visual, root_node_name="/robot", load_meshes=True)
        self.urdf_model = arm.urdf  # the kinematic model it was drawn from
        self.arm, self.visual = arm, visual
        # Until the first pose: every joint at 0, or the nearest value its limits allow.
        self.urdf.update_cfg(arm.urdf_configuration(np.clip(0.0, arm.lower, arm.upper)))
        self._choose_direction(arm)

    def _choose_direction(self, arm) -> None:
        """The view direction for this robot in this scene (`view_direction_for`); once per robot and
        scene, not at an extension."""
        key = (arm.joint_names, arm.ee_link, self.world_key[1], self.world_key[0])
        if key != self._direction_key:
            self._direction_key = key
            self.view_direction = view_direction_for(self, arm)
            self.urdf.update_cfg(arm.urdf_configuration(np.clip(0.0, arm.lower, arm.upper)))  # as drawn before

    def _arm_warning(self, line: str) -> None:
        self.arm_warnings.append(line)
        print(f"warning: {line}", file=sys.stderr, flush=True)

    def follow(self, snap) -> bool:
        """Re-pose the scene if the snapshot's cameras, work space, lattice or input map changed;
        True if it did (call before drawing the views, which depend on them)."""
        if snap.cameras is None:
            return False
        key = (snap.cameras, snap.workspace, tuple(snap.lattice_shape), snap.input_map)
        if key == self.world_key:
            return False
        if not snap.cameras_moved:
            self.home_cameras = snap.cameras  # another world, or the cameras put back
        self.set_world(*key)
        return True

    def update(self, snap, drawings: list[Drawing]) -> None:
        """Draw a snapshot; `drawings` are the camera views of it (one per camera, made by `self.views`
        after `follow(snap)`)."""
        not_drawn = None
        if snap.arm_version != self.arm_version:
            self.arm_version = snap.arm_version  # first: an arm that cannot be drawn is said once, not every frame
            try:
                self.set_arm(snap.arm)
            except NotDrawn as exc:  # the rest of the scene is drawn all the same
                not_drawn = exc
        with self.server.atomic():
            if snap.pose is not None and np.all(np.isfinite(snap.pose)) and self.arm is not None:
                # every joint of the URDF: off-chain ones at their neutral values, mimic ones following
                self.urdf.update_cfg(self.arm.urdf_configuration(snap.pose))
            self._update_markers(snap)
            self._show_extension(snap)
            for plane, drawing, seg, nodes, hi in zip(self.planes, drawings, self.segments, self.nodes, self.highlights):
                self._update_view(plane, drawing, seg, nodes, hi)
        if not_drawn is not None:
            raise not_drawn

    def show_caption(self, text: str | None) -> None:
        """The caption above the work space (None: none)."""
        self.caption.visible = text is not None
        if text is not None and self.caption.text != text:
            self.caption.text = text

    def _show_extension(self, snap) -> None:
        """The extended part of the last segment, from the unextended arm's tip to the end effector."""
        arm, base = snap.arm, snap.base_arm
        ok = snap.extended and base is not None and snap.pose is not None and np.all(np.isfinite(snap.pose))
        if ok:
            ends = np.stack([base.forward(snap.pose), arm.forward(snap.pose)])
            ok = drawable(ends)
        self.extension.visible = bool(ok)
        if ok:
            self.extension.points = ends[None].astype(np.float32)

    def _update_markers(self, snap) -> None:
        for handle, points in ((self.path, snap.path), (self.path_targets, snap.path_targets)):
            ok = points is not None and len(points) > 1 and drawable(points)
            handle.visible = bool(ok)
            if ok:
                handle.points = np.stack([points[:-1], points[1:]], 1).astype(np.float32)
        shown = snap.target is not None
        reach = snap.reach
        self.reach_label.visible = reach is not None
        if reach is not None:
            self.reach_label.text = reach_label(reach)
            self.reach_label.position = tuple(float(v) for v in reach.target + np.array([0.0, 0.0, 0.05]) * self.scale)
        for handle, point in ((self.target, snap.target), (self.gross, snap.gross), (self.final, snap.final)):
            ok = point is not None and drawable(point)
            handle.visible = bool(ok)
            if ok:
                handle.position = tuple(float(v) for v in point)
        if shown and snap.gross is not None and drawable(snap.gross) and drawable(snap.final) and drawable(snap.target):
            self.moves.points = np.array([[snap.gross, snap.final], [snap.final, snap.target]], np.float32)
            self.moves.visible = True
        else:
            self.moves.visible = False

    @staticmethod
    def _update_view(plane: CameraPlane, drawing: Drawing, seg, nodes, hi) -> None:
        # viser sends a property only when its value changed, so unchanged colours cost nothing.
        seg.visible = bool(len(drawing.segments))
        if len(drawing.segments):
            seg.points = plane.lift(drawing.segments)
            seg.colors = np.repeat(drawing.segment_colors[:, None, :], 2, axis=1)
        small = drawing.dot_sizes <= 1.0
        for handle, keep in ((nodes, small), (hi, ~small)):
            handle.visible = bool(keep.any())
            if keep.any():
                handle.points = plane.lift(drawing.dots[keep])
                handle.colors = np.ascontiguousarray(drawing.dot_colors[keep])


def view_direction_for(scene: Scene, arm) -> np.ndarray:
    """The direction near VIEW_DIRECTION from which `arm`, as `scene` draws it, hides the least of
    the image planes (app/framing.py), judged in poses that reach into the work space."""
    try:
        poses = arm_in_reach(scene.visual, arm, scene.world_key[1])
    except Exception:  # geometry trimesh cannot tell: the usual direction
        poses = []
    if not poses:
        return VIEW_DIRECTION
    planes, normals = [], []
    for cam, plane in zip(scene.world_key[0].cameras, scene.planes):
        T = cam.T_world_camera_opencv
        planes.append(plane.corners() @ T[:3, :3].T + T[:3, 3])
        normals.append(T[:3, 2])
    return best_direction(poses, planes, scene.framed_points(), normals, fov=np.radians(50.0))


def arm_in_reach(visual, arm, workspace, poses: int = 8) -> list[np.ndarray]:
    """For each of `poses` random poses whose end effector lies in the work space (as the learner's
    moves do), the corners (N, 3) of every part's bounding box of the drawn arm (`visual`, its
    yourdfpy model with meshes, is posed for it; the caller poses it back)."""
    rng = np.random.default_rng(0)
    thetas = random_poses(arm, 4000, rng)
    thetas = thetas[workspace.contains(arm.forward(thetas))][:poses]
    graph, found = visual.scene, []
    for theta in thetas:
        visual.update_cfg(arm.urdf_configuration(theta))
        points = []
        for node in graph.graph.nodes_geometry:
            transform, name = graph.graph.get(node)
            bounds = np.asarray(graph.geometry[name].bounds, float)
            points.append(box_corners(*bounds) @ transform[:3, :3].T + transform[:3, 3])
        if points:
            found.append(np.concatenate(points))
    return found


def reach_label(reach) -> str:
    """The label above a reached-for target: the winner node and the distance left."""
    where = "" if reach.inside_workspace else " · outside the work space"
    return f"winner {reach.winner} · {error_text(reach.errors[-1])} left{where}"


def box_label_position(workspace) -> tuple[float, float, float]:
    """The work space's label: at the box's bottom corner farthest from the arm's base (the origin),
    on the far side from where the arm reaches in."""
    corners = box_corners(workspace.low, workspace.high)
    bottom = corners[corners[:, 2] == np.min(corners[:, 2])]
    return tuple(float(v) for v in bottom[np.argmax(np.linalg.norm(bottom[:, :2], axis=1))])


def caption_position(workspace) -> tuple[float, float, float]:
    """The recording's caption: above the middle of the work space's far top edge."""
    low, high = np.asarray(workspace.low, float), np.asarray(workspace.high, float)
    return (float(high[0]), float((low[1] + high[1]) / 2), float(high[2] + 0.25 * (high[2] - low[2])))


def camera_label_position(camera, plane: "CameraPlane", workspace) -> tuple[float, float, float]:
    """A camera's label: at the top corner of its image plane farther from the work space's centre
    (away from the arm, which reaches into the box), a little above it."""
    T = camera.T_world_camera_opencv
    corners = plane.corners() @ T[:3, :3].T + T[:3, 3]
    top = corners[:2] if corners[0, 2] + corners[1, 2] >= corners[2, 2] + corners[3, 2] else corners[2:]
    centre = (np.asarray(workspace.low, float) + np.asarray(workspace.high, float)) / 2
    corner = top[np.argmax(np.linalg.norm(top - centre, axis=1))]
    return tuple(float(v) for v in corner)
