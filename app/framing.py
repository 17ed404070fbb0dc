"""Where the viewer's camera goes to show the whole scene: pure NumPy, no viser.

`framing(points, aspect, fov, direction)` places the eye along `direction` so that every point
(the arm, the work space, both cameras and their image planes: `Scene.framed_points`) is inside a
view of that vertical angle and width/height — the tightest such view, centred on what it shows,
not a sphere around it (which leaves a wide window half empty) — with a small margin.

The direction is VIEW_DIRECTION, into the corner of the two image planes (they face -x and -y in
the book's scene), from the work space's side and above, so both views are seen at about 50° — or,
for a robot whose body would stand in front of an image plane from there (the SO-100's upright
base, Talos's shoulder above the box), the direction near it from which the arm hides the least of both planes
(`best_direction`, chosen once per robot and scene from the arm's mesh vertices).
"""

from __future__ import annotations

import numpy as np

VIEW_DIRECTION = np.array([-0.62, -0.58, 0.53])  # from the scene's centre toward the eye
UP = np.array([0.0, 0.0, 1.0])
MARGIN = 1.08  # the points fill the view but for this share (8 %) on each side


def view_basis(direction=VIEW_DIRECTION) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(forward, right, up) unit vectors of a view looking along -direction with z up."""
    forward = -np.asarray(direction, float) / np.linalg.norm(direction)
    right = np.cross(forward, UP)
    right /= np.linalg.norm(right)
    return forward, right, np.cross(right, forward)


def framing(points, aspect: float, fov: float, direction=VIEW_DIRECTION, margin: float = MARGIN
            ) -> tuple[np.ndarray, np.ndarray]:
    """(eye, look_at) of the closest view along `direction` (vertical angle `fov` in radians, width /
    height `aspect`) that holds every point of `points` (N, 3), centred on them."""
    points = np.asarray(points, float).reshape(-1, 3)
    points = points[np.all(np.isfinite(points), axis=1)]
    if not len(points):
        points = np.zeros((1, 3))
    forward, right, up = view_basis(direction)
    tan_y = np.tan(fov / 2) / margin
    tan_x = tan_y * aspect
    centre = (points.min(axis=0) + points.max(axis=0)) / 2
    floor = 0.05 * (float(np.linalg.norm(points.max(axis=0) - points.min(axis=0))) or 1.0)

    def fit(centre):
        """The distance from `centre` at which every point is inside, and the points' image (u, v)."""
        rel = points - centre
        x, y, z = rel @ right, rel @ up, rel @ forward
        # a point at depth D + z is inside if |x| <= tan_x (D + z) and |y| <= tan_y (D + z)
        distance = max(float(np.max(np.abs(x) / tan_x - z)), float(np.max(np.abs(y) / tan_y - z)), floor)
        depth = np.maximum(distance + z, 1e-9)
        return distance, x / depth, y / depth

    for _ in range(4):  # the distance for the extents, then the view centred on them, again
        distance, u, v = fit(centre)
        centre = centre + (right * (u.max() + u.min()) + up * (v.max() + v.min())) / 2 * distance
    return centre - fit(centre)[0] * forward, centre


def box_corners(low, high) -> np.ndarray:
    """The 8 corners (8, 3) of an axis-aligned box."""
    low, high = np.asarray(low, float), np.asarray(high, float)
    return np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])])


def in_view(points, eye, look_at, aspect: float, fov: float) -> np.ndarray:
    """Whether each point (N, 3) is inside the view from `eye` toward `look_at` (z up): for tests
    and for checking a framing."""
    forward = np.asarray(look_at, float) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, UP)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rel = np.asarray(points, float) - eye
    depth = rel @ forward
    with np.errstate(divide="ignore", invalid="ignore"):
        return (depth > 0) & (np.abs(rel @ right / depth) <= np.tan(fov / 2) * aspect * (1 + 1e-9)) & (
            np.abs(rel @ up / depth) <= np.tan(fov / 2) * (1 + 1e-9))


def _image(points, eye, forward, right, up) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(u, v, depth) of points (N, 3) seen from `eye`: image coordinates in units of the focal length."""
    rel = np.asarray(points, float) - eye
    depth = rel @ forward
    with np.errstate(divide="ignore", invalid="ignore"):
        return rel @ right / depth, rel @ up / depth, depth


def hidden_share(arm_points, planes, eye, look_at, cells: int = 96) -> float:
    """The mean share of each image plane (planes: a list of (4, 3) corners) that the arm (its mesh
    vertices, arm_points (N, 3)) hides from `eye`: each plane sampled on a 12 × 12 grid, the arm's
    projection rasterised on a grid of `cells` across, a sample hidden where an arm point lies in
    front of it in the same or a neighbouring cell."""
    forward = np.asarray(look_at, float) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, UP)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    au, av, ad = _image(arm_points, eye, forward, right, up)
    keep = ad > 0
    au, av, ad = au[keep], av[keep], ad[keep]
    grid = np.linspace(0.02, 0.98, 12)
    shares = []
    samples = []
    for corners in planes:
        c = np.asarray(corners, float)
        a, b = np.meshgrid(grid, grid)
        samples.append(((1 - a) * (1 - b))[..., None] * c[0] + (a * (1 - b))[..., None] * c[1]
                       + (a * b)[..., None] * c[2] + ((1 - a) * b)[..., None] * c[3])
    pu, pv, _ = _image(np.concatenate([p.reshape(-1, 3) for p in samples]), eye, forward, right, up)
    if not len(au):
        return 0.0
    lo = np.minimum([au.min(), av.min()], [pu.min(), pv.min()])
    hi = np.maximum([au.max(), av.max()], [pu.max(), pv.max()])
    size = float(np.max(hi - lo)) / cells or 1.0
    nearest = np.full((cells + 3, cells + 3), np.inf)
    iu, iv = ((au - lo[0]) / size).astype(int) + 1, ((av - lo[1]) / size).astype(int) + 1
    for du in (-1, 0, 1):  # each arm point covers its cell and the neighbouring ones
        for dv in (-1, 0, 1):
            np.minimum.at(nearest, (np.clip(iu + du, 0, cells + 2), np.clip(iv + dv, 0, cells + 2)), ad)
    for plane in samples:
        u, v, d = _image(plane.reshape(-1, 3), eye, forward, right, up)
        cu = np.clip(((u - lo[0]) / size).astype(int) + 1, 0, cells + 2)
        cv = np.clip(((v - lo[1]) / size).astype(int) + 1, 0, cells + 2)
        shares.append(float(np.mean(nearest[cu, cv] < d)))
    return float(np.mean(shares))


def best_direction(arm_poses, planes, scene_points, normals, fov: float, aspect: float = 1.4,
                   around=VIEW_DIRECTION) -> np.ndarray:
    """The view direction (toward the eye) near `around` — turned by up to 45° about the vertical,
    raised or lowered by up to 24° — from which the arm (arm_poses: a list of (N, 3) points, one per pose it
    takes) hides the least of the image planes on average (`hidden_share`, in steps of 3 %; the
    nearest to `around` of the best), each plane seen at least 20° from edge-on (`normals`: the
    planes' normals; `around` sees the book's at about 60° and 57° from face-on)."""
    around = np.asarray(around, float) / np.linalg.norm(around)
    azimuth0 = np.arctan2(around[1], around[0])
    elevation0 = np.arcsin(around[2])
    best = None
    for turn in (0, -15, 15, -30, 30, -45, 45):
        for rise in (0, -12, 12, -24, 24):
            az, el = azimuth0 + np.radians(turn), elevation0 + np.radians(rise)
            direction = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
            if any(abs(direction @ (n / np.linalg.norm(n))) < np.cos(np.radians(70)) for n in normals):
                continue
            eye, look_at = framing(scene_points, aspect, fov, direction)
            hidden = np.mean([hidden_share(points, planes, eye, look_at) for points in arm_poses])
            score = (round(hidden / 0.03), abs(turn) + abs(rise))
            if best is None or score < best[0]:
                best = (score, direction)
    return around if best is None else best[1]
