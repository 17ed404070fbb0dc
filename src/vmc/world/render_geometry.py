"""What the rendered cameras see: the arm's visual geometry link by link, the marker ball, the ground.

Ground truth, for the simulated physics of light (vmc.world.render): the learner never reads it.

Each link of the URDF keeps its visual geometry in its own frame, built once: the primitives
(spheres, cylinders, boxes: exact, intersected analytically) and one triangle mesh of all its mesh
visuals with an Embree acceleration structure (embreex, through which trimesh casts rays too). A
new pose moves the rays into each link's frame instead, so it costs no rebuild. Where a link is
comes from the arm's chain: pose = `ArmModel.frames(θ)[frame] @ offset`, with `offset` read once
from the URDF's own forward kinematics (yourdfpy) at the neutral pose; links fixed to the root
(the base) have frame -1 and stand where `offset` puts them.

The marker is a small ball on the end effector, along the tool direction
(`ArmModel.tool_direction`) two radii clear of the arm's own geometry there, so that no part of
the hand or the segment's end cap swallows it or hides a rim of it, and further out where the
hand or wrist is wide (until it hides the ball's centre from at most a tenth of all directions:
the 3-joint arm and the Panda 2 radii, the UR5 3, the xArm7 4): its centre is `marker_offset`
from the end-effector frame. (One radius clear, the 3-joint arm's end cap, wider than the ball,
hid part of it from camera 2 at a quarter of the poses the learner had learnt after 3000 steps,
which put the centroid 0.45 px off in the median; two radii clear, at none of them.) Nothing is
drawn to hold it (a rod a third of its radius thick, one radius clear, hid a strip of it from
85 % of camera 2's views). Visuals of the end-effector link that enclose the end-effector point
(the red tool ball of the bundled arms) give way to it. The ground is the plane under the robot's
base.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from ..core.checks import first_line
from .urdf import RobotModelError

DEFAULT_COLOUR = np.array([0.7, 0.7, 0.7])  # a visual without a colour of its own
# The marker sits at least this many radii clear of the arm's own geometry along the tool
# direction: a gap between the ball and a coloured link (whose colour would blend into the ball's
# edge), wide enough that a link's rim wider than the ball does not hide part of it from most views;
# and further out, a radius at a time (up to MARKER_CLEARANCE_MAX), until the geometry that moves
# with the end effector hides its centre from at most MARKER_HIDDEN of all directions.
MARKER_CLEARANCE, MARKER_CLEARANCE_MAX, MARKER_HIDDEN = 2.0, 12.0, 0.10


@dataclasses.dataclass(frozen=True, eq=False)
class Primitive:
    """One analytic solid of a link: "sphere", "cylinder" (axis z, centred) or "box" (centred).

    rotation (3, 3), shift (3,): the link frame -> the solid's frame, p' = rotation @ p + shift.
    size (3,): sphere (radius, 0, 0); cylinder (radius, half length, 0); box half extents.
    colour (3,): RGB in [0, 1].
    """

    kind: str
    rotation: np.ndarray
    shift: np.ndarray
    size: np.ndarray
    colour: np.ndarray


class LinkMesh:
    """A link's triangles in its own frame, with one Embree acceleration structure built here, once."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, colours: np.ndarray):
        try:
            from embreex import rtcore_scene
            from embreex.mesh_construction import TriangleMesh
        except ImportError:
            raise RobotModelError("rendered cameras need embreex for an arm with meshes: pip install -e '.[vision]'") from None

        self.vertices, self.faces = np.asarray(vertices, dtype=float), np.asarray(faces, dtype=np.int64)
        self.scene = rtcore_scene.EmbreeScene()
        TriangleMesh(self.scene, self.vertices.astype(np.float32), self.faces.astype(np.int32))
        tri = self.vertices[self.faces]
        normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        self.normals = normals / np.where(length > 0, length, 1.0)
        self.colours = np.asarray(colours, dtype=float)
        # The mesh's bounding box in the link frame, a little larger than float32 rays need.
        pad = 1e-6 * (1.0 + np.abs(self.vertices).max())
        self.low, self.high = self.vertices.min(axis=0) - pad, self.vertices.max(axis=0) + pad
        self.corners = np.array([[(self.high if (c >> k) & 1 else self.low)[k] for k in range(3)] for c in range(8)])

    def cast(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest hit of each ray (link frame, unit directions): distance (inf: none) and face (-1: none)."""
        hit = self.scene.run(np.ascontiguousarray(origins, dtype=np.float32),
                             np.ascontiguousarray(directions, dtype=np.float32), output=1)
        face = hit["primID"].astype(np.int64)
        return np.where(face >= 0, hit["tfar"].astype(float), np.inf), face


@dataclasses.dataclass(eq=False)
class Link:
    """One link's geometry in its frame; where it is: frames(θ)[frame] @ offset (frame -1: offset)."""

    name: str
    frame: int
    offset: np.ndarray
    primitives: tuple[Primitive, ...]
    mesh: LinkMesh | None
    centre: np.ndarray  # bounding sphere, link frame
    radius: float


@dataclasses.dataclass(eq=False)
class SceneGeometry:
    """The arm's links, the marker's place on the end effector, and the ground plane z = ground."""

    links: tuple[Link, ...]
    marker_offset: np.ndarray  # (3,) the marker's centre in the end-effector frame
    marker_radius: float
    ground: float
    checker: float  # the ground's squares' side

    def link_poses(self, frames: np.ndarray) -> np.ndarray:
        """(..., n_links, 4, 4) world poses of the links from the arm's frames (..., M + 1, 4, 4)."""
        out = np.empty(frames.shape[:-3] + (len(self.links), 4, 4))
        for i, link in enumerate(self.links):
            out[..., i, :, :] = link.offset if link.frame < 0 else frames[..., link.frame, :, :] @ link.offset
        return out

    def marker_centres(self, frames: np.ndarray) -> np.ndarray:
        """(..., 3) where the marker's centre is, from the arm's frames (..., M + 1, 4, 4)."""
        ee = frames[..., -1, :, :]
        m = self.marker_offset
        return ee[..., :3, 0] * m[0] + ee[..., :3, 1] * m[1] + ee[..., :3, 2] * m[2] + ee[..., :3, 3]

    @property
    def faces(self) -> int:
        return sum(link.mesh.faces.shape[0] for link in self.links if link.mesh is not None)


def neutral_pose(arm) -> np.ndarray:
    """θ (L,) with every joint at 0 where its limits allow, else at the middle of its range."""
    lower, upper = np.asarray(arm.lower, dtype=float), np.asarray(arm.upper, dtype=float)
    middle = np.where(np.isfinite(lower) & np.isfinite(upper), 0.5 * (lower + upper), 0.0)
    return np.where((lower <= 0.0) & (0.0 <= upper), 0.0, middle)


def scene_geometry(body, marker_radius: float, workspace, package_path=()) -> SceneGeometry:
    """The rendered cameras' scene for the arm `body` (an ArmModel, lengthened or not).

    Raises RobotModelError (one line) when a mesh file of the arm is missing: pictures of a
    stand-in arm would teach the learner another robot.
    """
    from .meshes import visual_model

    missing = []
    urdf = visual_model(body, package_path, warn=missing.append)
    if missing:
        raise RobotModelError(f"rendered cameras need every mesh of the arm: {missing[0]}")
    theta0 = neutral_pose(body)
    urdf.update_cfg(body.urdf_configuration(theta0))
    frames0 = body.frames(theta0)
    chain = {name: j for j, name in enumerate(body.chain_names)}
    parent = {joint.child: joint for joint in urdf.robot.joints}
    materials = {m.name: m for m in urdf.robot.materials}
    links = []
    for link in urdf.robot.links:
        frame, up = -1, link.name
        while up in parent:
            if parent[up].name in chain:
                frame = chain[parent[up].name]
                break
            up = parent[up].parent
        pose = urdf.get_transform(frame_to=link.name)
        offset = pose if frame < 0 else np.linalg.inv(frames0[frame]) @ pose
        drop_at = np.zeros(3) if link.name == body.ee_link else None
        built = _link(link, frame, offset, materials, drop_at)
        if built is not None:
            links.append(built)
    clearance = _clearance(links, frames0, body, marker_radius)
    direction = body.tip[:3, :3].T @ body.tool_direction  # the tool direction in the end-effector frame
    reach = clearance + (1.0 + _gap(links, frames0, direction, clearance, marker_radius)) * marker_radius
    base = [_points(link) @ link.offset[:3, :3].T + link.offset[:3, 3] for link in links if link.frame < 0]
    floor = min(float(p[:, 2].min()) for p in base) if base else float(workspace.low[2])
    ground = min(floor, float(workspace.low[2]) - 2.0 * marker_radius)
    return SceneGeometry(tuple(links), reach * direction, float(marker_radius), ground, workspace.length / 5)


def _colour(visual, materials) -> np.ndarray | None:
    material = visual.material
    if material is None:
        return None
    if material.color is None and material.name in materials:
        material = materials[material.name]
    return None if material.color is None else np.asarray(material.color.rgba, dtype=float)[:3]


def _link(link, frame: int, offset: np.ndarray, materials: dict, drop_at) -> Link | None:
    """A link's primitives and merged mesh (None if it has no visual geometry)."""
    primitives, vertices, faces, colours = [], [], [], []
    for visual in link.visuals:
        geometry = visual.geometry
        if geometry is None:
            continue
        origin = np.eye(4) if visual.origin is None else np.asarray(visual.origin, dtype=float)
        colour = _colour(visual, materials)
        if geometry.mesh is not None:
            for v, f, c in _mesh_parts(geometry.mesh, origin):
                faces.append(f + sum(len(x) for x in vertices))
                vertices.append(v)
                colours.append(np.broadcast_to(c if colour is None else colour, (len(f), 3)))
            continue
        solid = _primitive(geometry, origin, DEFAULT_COLOUR if colour is None else colour)
        if solid is not None and not (drop_at is not None and _inside(solid, drop_at)):
            primitives.append(solid)
    mesh = LinkMesh(np.concatenate(vertices), np.concatenate(faces), np.concatenate(colours)) if faces else None
    if mesh is None and not primitives:
        return None
    draft = Link(link.name, frame, offset, tuple(primitives), mesh, np.zeros(3), 0.0)
    points = _points(draft)
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    draft.centre, draft.radius = centre, float(np.linalg.norm(points - centre, axis=1).max()) * (1 + 1e-9) + 1e-12
    return draft


def _primitive(geometry, origin: np.ndarray, colour: np.ndarray) -> Primitive | None:
    rotation, shift = origin[:3, :3].T, -origin[:3, :3].T @ origin[:3, 3]
    if geometry.sphere is not None:
        size = (float(geometry.sphere.radius), 0.0, 0.0)
        kind = "sphere"
    elif geometry.cylinder is not None:
        size = (float(geometry.cylinder.radius), 0.5 * float(geometry.cylinder.length), 0.0)
        kind = "cylinder"
    elif geometry.box is not None:
        size = tuple(0.5 * np.asarray(geometry.box.size, dtype=float))
        kind = "box"
    else:
        return None
    return Primitive(kind, rotation, shift, np.asarray(size, dtype=float), np.asarray(colour, dtype=float))


def _inside(solid: Primitive, point: np.ndarray) -> bool:
    p = solid.rotation @ point + solid.shift
    r, h, _ = solid.size
    if solid.kind == "sphere":
        return bool(p @ p < r * r)
    if solid.kind == "cylinder":
        return bool(p[0] ** 2 + p[1] ** 2 < r * r and abs(p[2]) < h)
    return bool(np.all(np.abs(p) < solid.size))


def _mesh_parts(mesh, origin: np.ndarray):
    """(vertices in the link frame, faces, RGB) of each part of a mesh file, scaled and placed."""
    import trimesh

    from .meshes import _read_mesh

    path = mesh.filename
    try:
        scene = _read_mesh(path, os.path.getmtime(path), False)
    except OSError as exc:
        raise RobotModelError(f"cannot read mesh file {path}: {first_line(exc)}") from None
    scale = np.ones(3) if mesh.scale is None else np.broadcast_to(np.asarray(mesh.scale, dtype=float), (3,))
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        part = scene.geometry.get(name)
        if not isinstance(part, trimesh.Trimesh) or not len(part.faces):
            continue
        v = part.vertices @ transform[:3, :3].T + transform[:3, 3]
        v = (v * scale) @ origin[:3, :3].T + origin[:3, 3]
        yield v, np.asarray(part.faces, dtype=np.int64), _mesh_colour(part)


def _mesh_colour(part) -> np.ndarray:
    """A mesh part's own colour: its material's main colour (COLLADA), or its uniform colour."""
    visual = part.visual
    for owner in (getattr(visual, "material", None), visual):
        colour = getattr(owner, "main_color", None) if owner is not None else None
        if colour is not None:
            return np.asarray(colour, dtype=float)[:3] / 255.0
    return DEFAULT_COLOUR


def _points(link: Link) -> np.ndarray:
    """Points (P, 3) that bound the link's geometry, in its frame."""
    points = [] if link.mesh is None else [link.mesh.vertices]
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    for solid in link.primitives:
        r, h, _ = solid.size
        extent = {"sphere": (r, r, r), "cylinder": (r, r, h), "box": tuple(solid.size)}[solid.kind]
        local = corners * np.asarray(extent)
        points.append((local - solid.shift) @ solid.rotation)  # back to the link frame
    return np.concatenate(points)


def _gap(links, frames0: np.ndarray, direction: np.ndarray, clearance: float, radius: float) -> float:
    """How many radii the marker's ball stands clear of the arm: MARKER_CLEARANCE, or more until the
    links moving with the end effector hide its centre from at most MARKER_HIDDEN of 2000 directions
    spread evenly over the sphere (a wide hand or wrist hides a small ball close to it from many
    views; the learner learns nothing from a move it does not see, and stays where it does not see)."""
    from .render import nearest_hits

    k = np.arange(2000) + 0.5  # a Fibonacci sphere: directions spread evenly, the same every time
    z, phi = 1.0 - 2.0 * k / 2000, np.pi * (1.0 + np.sqrt(5.0)) * k
    rays = np.stack([np.sqrt(1.0 - z * z) * np.cos(phi), np.sqrt(1.0 - z * z) * np.sin(phi), z], axis=1)
    ee = frames0[-1]
    axis = ee[:3, :3] @ direction
    rigid = [link for link in links if link.frame == len(frames0) - 2]
    gap = MARKER_CLEARANCE
    while gap < MARKER_CLEARANCE_MAX:
        centre = ee[:3, 3] + (clearance + (1.0 + gap) * radius) * axis
        hidden = np.isfinite(nearest_hits(rigid, frames0, np.broadcast_to(centre, rays.shape).copy(), rays)).mean()
        if hidden <= MARKER_HIDDEN:
            break
        gap += 1.0
    return gap


def _clearance(links, frames0: np.ndarray, body, radius: float) -> float:
    """How far the geometry moving with the end effector reaches beyond the end-effector point along
    the tool direction, within the marker's radius of its axis (0 where nothing does)."""
    from .render import nearest_hits

    ee = frames0[-1]
    direction = ee[:3, :3] @ (body.tip[:3, :3].T @ body.tool_direction)
    side = np.cross(direction, [1.0, 0.0, 0.0] if abs(direction[0]) < 0.9 else [0.0, 1.0, 0.0])
    side /= np.linalg.norm(side)
    other = np.cross(direction, side)
    grid = np.linspace(-1.0, 1.0, 9)
    offsets = np.array([(a, b) for a in grid for b in grid if a * a + b * b <= 1.0]) * radius
    far = 40.0 * radius
    origins = ee[:3, 3] + far * direction + offsets[:, :1] * side + offsets[:, 1:] * other
    directions = np.broadcast_to(-direction, origins.shape).copy()
    rigid = [link for link in links if link.frame == len(frames0) - 2]
    t = nearest_hits(rigid, frames0, origins, directions)
    reach = far - t[np.isfinite(t)]
    return float(max(0.0, reach.max())) if reach.size else 0.0
