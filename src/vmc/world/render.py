"""The simulated physics of light: each camera's picture of the world, ray by ray.

A picture is cast from the camera's pinhole through its pixels: the same pose and focal length as
`vmc.world.cameras.PinholeCamera`, so a point the pinhole model puts at image coordinates u lands
in the pixel that covers u. `Grid` is a camera's pixel array (pixels across, pitch, centred on the
optical axis, as `vmc.world.sensors` lays out a sensor). Each pixel averages `samples`² rays
spread over its area, as a real pixel integrates the light that falls on it; the edges of the
balls are then grey levels, which is what a sub-pixel centroid needs.

What a ray meets first gives its colour: the ground (a plane of grey squares; grey sky above),
the marker and the target (exact spheres that glow in their own colour, so light and shade do not
change them), or a link of the arm (vmc.world.render_geometry), lit from above and from the
camera. The analytic shapes are intersected in compiled loops (vmc.world.raycast); each link's
mesh has its own Embree structure, built once in the link's frame, and the rays are moved into
that frame instead (a new pose costs no rebuild). Per link, only the rays through the pixels its
bounding sphere can cover and that meet that sphere before anything nearer are cast.

Nothing is shared between rays: a pixel's colour is the same whichever other pixels, pictures or
networks are cast with it, so a window of a sensor gives exactly the full picture's pixels there,
and networks learning in lockstep see exactly what each would alone.
"""

from __future__ import annotations

import dataclasses

import numpy as np

MARKER_COLOUR = np.array([0.0, 1.0, 0.0])  # green: the marker on the end effector
TARGET_COLOUR = np.array([1.0, 0.0, 1.0])  # magenta: the target


@dataclasses.dataclass(frozen=True)
class Grid:
    """A camera's pixel array: `width` × `height` square pixels of side `pitch` (image-plane length
    units), centred on the optical axis; column 0 on the image's left, row 0 at its top."""

    camera: object  # vmc.world.cameras.PinholeCamera
    width: int
    height: int
    pitch: float

    def pixels(self, uv: np.ndarray) -> np.ndarray:
        """Image coordinates (..., 2) -> pixel coordinates (column, row) (..., 2); pixel (c, r) spans [c, c + 1)."""
        uv = np.asarray(uv, dtype=float)
        return np.stack([uv[..., 0] / self.pitch + 0.5 * self.width, 0.5 * self.height - uv[..., 1] / self.pitch], -1)

    def image(self, colrow: np.ndarray) -> np.ndarray:
        """Pixel coordinates (column, row) (..., 2) -> image coordinates (..., 2)."""
        colrow = np.asarray(colrow, dtype=float)
        return np.stack([(colrow[..., 0] - 0.5 * self.width) * self.pitch,
                         (0.5 * self.height - colrow[..., 1]) * self.pitch], -1)


def camera_arrays(grids) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rotations (C, 3, 3), positions (C, 3), geometry (C, 4): pitch, width, height, focal length),
    kept with the list of grids (a world that keeps its grids computes them once)."""
    cached = _CAMERA_ARRAYS.get(id(grids))
    if cached is not None and cached[0] is grids:
        return cached[1]
    arrays = (np.stack([g.camera.rotation for g in grids]).astype(float),
              np.stack([np.asarray(g.camera.position, dtype=float) for g in grids]),
              np.array([[g.pitch, g.width, g.height, g.camera.focal_length] for g in grids], dtype=float))
    if len(_CAMERA_ARRAYS) > 64:
        _CAMERA_ARRAYS.clear()
    _CAMERA_ARRAYS[id(grids)] = (grids, arrays)
    return arrays


_CAMERA_ARRAYS: dict = {}


def sphere_windows(grids, cams, centres, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The sensor window (row0, col0, height, width) (V, 4) that holds every pixel a sphere of
    `radius` at centres (V, 3) can cover in camera cams[v]'s picture, and one more on each side;
    and (V,) whether that sphere lies wholly in front of the camera (else it has no window)."""
    from . import raycast

    V = len(cams)
    full = np.array([[0, 0, g.height, g.width] for g in grids], dtype=np.int64)[cams]
    rects, ahead = np.empty((V, 1, 4), dtype=np.int64), np.empty((V, 1), dtype=bool)
    raycast.sphere_rects(cams, full, *camera_arrays(grids), np.ascontiguousarray(centres, dtype=float)[:, None],
                         np.array([radius]), rects, ahead)
    r = rects[:, 0]
    return np.stack([r[:, 0], r[:, 2], r[:, 1] - r[:, 0], r[:, 3] - r[:, 2]], -1), ahead[:, 0]


class Solids:
    """The links' analytic solids as the arrays the compiled loops take (built once per scene)."""

    def __init__(self, geometry):
        links = geometry.links
        pairs = [(l, p) for l, link in enumerate(links) for p in link.primitives]
        kinds = {"sphere": 0, "cylinder": 1, "box": 2}
        self.link = np.array([l for l, _ in pairs], dtype=np.int64)
        self.kinds = np.array([kinds[p.kind] for _, p in pairs], dtype=np.int64)
        self.rots = np.array([p.rotation for _, p in pairs], dtype=float).reshape(-1, 3, 3)
        self.shifts = np.array([p.shift for _, p in pairs], dtype=float).reshape(-1, 3)
        self.sizes = np.array([p.size for _, p in pairs], dtype=float).reshape(-1, 3)
        self.colours = np.array([p.colour for _, p in pairs], dtype=float).reshape(-1, 3)
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
        extent = np.array([{"sphere": (r, r, r), "cylinder": (r, r, h), "box": tuple(p.size)}[p.kind]
                           for _, p in pairs for r, h in [p.size[:2]]], dtype=float).reshape(-1, 3)
        # The corners of each solid's box in its link's frame: p = Rᵀ (p' - shift).
        local = signs[None] * extent[:, None] - self.shifts[:, None]
        self.corners = np.einsum("qkj,qji->qki", local, self.rots) if len(pairs) else np.zeros((0, 8, 3))
        self.centres = np.array([link.centre for link in links], dtype=float)
        self.radii = np.array([link.radius for link in links], dtype=float)
        self.meshes = [(l, link.mesh) for l, link in enumerate(links) if link.mesh is not None]

    def arrays(self) -> tuple:
        return self.kinds, self.rots, self.shifts, self.sizes


def solids(geometry) -> Solids:
    """The scene's Solids, made on first use and kept with it."""
    cached = getattr(geometry, "_solids", None)
    if cached is None:
        cached = geometry._solids = Solids(geometry)
    return cached


def render(geometry, grids, cams, windows, link_poses, balls, ball_colours, samples: int = 3,
           fill: float = 0.0, rays: bool = False, nearest_first: bool = False):
    """V pictures (V, H, W, 3), each at the top left of a common frame (H, W the largest window; `fill` beyond).

    geometry: vmc.world.render_geometry.SceneGeometry; grids: one Grid per camera; cams (V,) which
    camera each picture is from; windows (V, 4) (row0, col0, height, width) in that camera's grid;
    link_poses (V, n_links, 4, 4) the links' world poses in each picture; balls (V, B, 3) the
    glowing balls' centres (NaN: absent), all of radius geometry.marker_radius, colours (B, 3);
    samples: rays per pixel along each side. With `rays`, also each ray's colour (n, 3) (pixel by
    pixel, row by row, samples² rays per pixel), for tests of what a ray met. `nearest_first`: the
    meshes in order of distance (for whole pictures; see `_meshes`).
    """
    from . import raycast

    cams = np.ascontiguousarray(cams, dtype=np.int64).reshape(-1)
    windows = np.ascontiguousarray(windows, dtype=np.int64).reshape(-1, 4)
    V = len(cams)
    H, W = (int(windows[:, 2].max()), int(windows[:, 3].max())) if V else (0, 0)
    out = np.full((V, H, W, 3), fill)
    n = int((windows[:, 2] * windows[:, 3]).sum()) * samples * samples
    if n == 0:
        return (out, np.zeros((0, 3))) if rays else out
    sol = solids(geometry)
    cameras = camera_arrays(grids)
    poses = np.ascontiguousarray(link_poses, dtype=float)
    balls = np.ascontiguousarray(balls, dtype=float)
    t, colour, dirs = np.empty(n), np.empty((n, 3)), np.empty((n, 3))
    raycast.cast(cams, windows, samples, *cameras, float(geometry.ground), float(geometry.checker), balls,
                 float(geometry.marker_radius), np.ascontiguousarray(ball_colours, dtype=float), poses,
                 sol.link, sol.corners, *sol.arrays(), sol.colours, t, colour, dirs)
    if sol.meshes:
        _meshes(sol, windows, samples, poses, t, colour, dirs, cameras, cams, nearest_first)
    raycast.pixels(windows, samples, colour, out)
    return (out, colour) if rays else out


def _meshes(sol: Solids, windows, samples, poses, t, colour, dirs, cameras, cams, nearest_first: bool) -> None:
    """Each link's mesh, through its own Embree structure, on the rays that may meet it: through the
    pixels its bounding box can cover, entering that box before what they met so far. The links go
    in the URDF's order, or with `nearest_first` nearest the cameras first (faster for a whole
    picture; where two meshes meet a ray at exactly the same distance the first one's colour wins,
    so the learner's pictures keep one order whatever else is cast with them)."""
    from . import raycast

    V, n = len(cams), len(t)
    links = np.array([l for l, _ in sol.meshes], dtype=np.int64)
    corners = np.array([mesh.corners for _, mesh in sol.meshes])
    rects = np.empty((V, len(links), 4), dtype=np.int64)
    raycast.solid_rects(cams, windows, *cameras, poses, links, corners, rects)
    covered = ((rects[..., 1] > rects[..., 0]) & (rects[..., 3] > rects[..., 2])).any(axis=0)
    if not covered.any():
        return  # no mesh's box reaches into any window
    full = np.zeros((V, len(sol.radii), 4), dtype=np.int64)  # indexed by link
    full[:, links] = rects
    index, origins, directions = np.empty(n, dtype=np.int64), np.empty((n, 3), dtype=np.float32), \
        np.empty((n, 3), dtype=np.float32)
    views = np.empty(n, dtype=np.int64)
    raycast.ray_views(windows, samples, views)
    order = range(len(sol.meshes))
    if nearest_first:  # the rays a near link stops skip the far ones
        middle = np.array([0.5 * (mesh.low + mesh.high) for _, mesh in sol.meshes])
        P = poses[:, links]
        centres = np.einsum("vkij,kj->vki", P[..., :3, :3], middle) + P[..., :3, 3]
        order = np.argsort(np.linalg.norm(centres - cameras[1][cams][:, None], axis=-1).mean(axis=0), kind="stable")
    for k in order:
        (l, mesh), reaches = sol.meshes[k], covered[k]
        if not reaches:
            continue
        count = raycast.mesh_rays(l, windows, samples, poses, mesh.low, mesh.high, full, t, dirs, cameras[1], cams,
                                  index, origins, directions)
        if count == 0:
            continue
        tfar, face = mesh.cast(origins[:count], directions[:count])
        raycast.mesh_hits(index, count, tfar, face, views, l, poses, mesh.normals, mesh.colours, t, colour, dirs)


def nearest_hits(links, frames: np.ndarray, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Distances (n,) along world rays (unit directions) to the first of `links` posed by one set of
    the arm's frames (M + 1, 4, 4); inf where they meet none."""
    from . import raycast

    from .render_geometry import SceneGeometry

    origins, directions = np.ascontiguousarray(origins, dtype=float), np.ascontiguousarray(directions, dtype=float)
    poses = np.array([link.offset if link.frame < 0 else frames[link.frame] @ link.offset for link in links]).reshape(-1, 4, 4)
    sol = Solids(SceneGeometry(tuple(links), np.zeros(3), 0.0, 0.0, 1.0))
    t = np.empty(len(origins))
    raycast.solid_hits(origins, directions, poses, sol.link, *sol.arrays(), t)
    for l, mesh in sol.meshes:
        P = poses[l]
        o, d = (origins - P[:3, 3]) @ P[:3, :3], directions @ P[:3, :3]
        t = np.minimum(t, mesh.cast(o, d)[0])
    return t
