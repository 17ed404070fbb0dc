"""The rays of the rendered cameras, compiled with numba: the ground, the balls and the links' solids.

vmc.world.render drives these loops; the links' meshes go through Embree there (embreex), the
analytic shapes here: a plane, spheres, cylinders and boxes, each intersected exactly. A learning
step casts a few thousand rays in a few windows, so what a picture costs is the calls around it;
one compiled pass over all the pictures' rays keeps that to microseconds (a NumPy version of the
same arithmetic took 5.6 ms for one network's move, 25 times as long as the learning rule).

Each ray's colour depends on that ray alone, with the same arithmetic in the same order whatever
else is cast (no fused multiply-adds: numba's default), so a window's pixels are the full
picture's, and networks learning together see what each would alone.

Cameras are given as arrays per camera c: rotation (C, 3, 3) (rows: right, up, forward), position
(C, 3), and `geometry` (C, 4): pixel pitch, width and height in pixels, focal length. A picture v
is a window (row0, col0, height, width) of camera cams[v]'s pixels; its rays are pixel by pixel,
row by row, each pixel's samples² rays together, at (b + ½)/samples, (a + ½)/samples of the pixel.
"""

from __future__ import annotations

import numba
import numpy as np

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")

SKY = 0.8  # grey
GROUND_SHADES = (0.52, 0.44)  # the ground's two squares (grey)
LIGHT = (0.2785430072655778, 0.18569533817705186, 0.9284766908852593)  # unit vector towards the light above
AMBIENT, DIFFUSE, HEADLIGHT = 0.3, 0.45, 0.25
SPHERE, CYLINDER, BOX = 0, 1, 2


_inline = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")


@_inline
def _ray(cam, row, col, a, b, samples, cam_rot, cam_geometry):
    """The unit direction (dx, dy, dz) of the ray through sub-sample (a, b) of pixel (row, col) of camera cam."""
    pitch, width, height, f = cam_geometry[cam, 0], cam_geometry[cam, 1], cam_geometry[cam, 2], cam_geometry[cam, 3]
    u = (col + (b + 0.5) / samples - 0.5 * width) * pitch
    v = (0.5 * height - row - (a + 0.5) / samples) * pitch
    dx = u * cam_rot[cam, 0, 0] + v * cam_rot[cam, 1, 0] + f * cam_rot[cam, 2, 0]
    dy = u * cam_rot[cam, 0, 1] + v * cam_rot[cam, 1, 1] + f * cam_rot[cam, 2, 1]
    dz = u * cam_rot[cam, 0, 2] + v * cam_rot[cam, 1, 2] + f * cam_rot[cam, 2, 2]
    norm = np.sqrt(dx * dx + dy * dy + dz * dz)
    return dx / norm, dy / norm, dz / norm


@_inline
def _sphere(ox, oy, oz, dx, dy, dz, cx, cy, cz, r):
    """Distance along the unit ray (o, d) to the sphere of centre c and radius r (inf: missed)."""
    x, y, z = ox - cx, oy - cy, oz - cz
    b = x * dx + y * dy + z * dz
    c = x * x + y * y + z * z - r * r
    disc = b * b - c
    if disc < 0:
        return np.inf
    t = -b - np.sqrt(disc)
    return t if t > 0 else np.inf


@_inline
def _inside_sphere(ox, oy, oz, cx, cy, cz, r):
    """True where the point o lies in the sphere (a ray from it enters the sphere behind its start)."""
    x, y, z = ox - cx, oy - cy, oz - cz
    return x * x + y * y + z * z <= r * r


@_inline
def _solid(kind, ox, oy, oz, dx, dy, dz, s0, s1, s2):
    """(distance, normal) of one solid along (o, d) in its own frame (distance inf: missed)."""
    if kind == SPHERE:
        t = _sphere(ox, oy, oz, dx, dy, dz, 0.0, 0.0, 0.0, s0)
        if t == np.inf:
            return t, 0.0, 0.0, 0.0
        return t, (ox + t * dx) / s0, (oy + t * dy) / s0, (oz + t * dz) / s0
    if kind == CYLINDER:
        best, nx, ny, nz = np.inf, 0.0, 0.0, 0.0
        a = dx * dx + dy * dy
        b = ox * dx + oy * dy
        c = ox * ox + oy * oy - s0 * s0
        disc = b * b - a * c
        if a > 0 and disc >= 0:
            t = (-b - np.sqrt(disc)) / a
            z = oz + t * dz
            if t > 0 and abs(z) <= s1:
                best, nx, ny, nz = t, (ox + t * dx) / s0, (oy + t * dy) / s0, 0.0
        if dz != 0:
            face = -s1 if dz > 0 else s1  # the cap a ray enters by
            t = (face - oz) / dz
            x, y = ox + t * dx, oy + t * dy
            if t > 0 and t < best and x * x + y * y <= s0 * s0:
                best, nx, ny, nz = t, 0.0, 0.0, (1.0 if face > 0 else -1.0)
        return best, nx, ny, nz
    enter, leave, axis, sign = -np.inf, np.inf, 0, 1.0
    for k in range(3):
        o = ox if k == 0 else (oy if k == 1 else oz)
        d = dx if k == 0 else (dy if k == 1 else dz)
        e = s0 if k == 0 else (s1 if k == 1 else s2)
        if d == 0:
            if abs(o) > e:
                return np.inf, 0.0, 0.0, 0.0
            continue
        t1, t2 = (-e - o) / d, (e - o) / d
        lo, hi = min(t1, t2), max(t1, t2)
        if lo > enter:
            enter, axis, sign = lo, k, (-1.0 if d > 0 else 1.0)
        leave = min(leave, hi)
    if not (enter <= leave and enter > 0):
        return np.inf, 0.0, 0.0, 0.0
    return enter, (sign if axis == 0 else 0.0), (sign if axis == 1 else 0.0), (sign if axis == 2 else 0.0)


@_inline
def _shade(r, g, b, nx, ny, nz, dx, dy, dz):
    """A base colour lit from above and from the camera, the normal turned to the ray: (r, g, b)."""
    facing = nx * dx + ny * dy + nz * dz
    sign = -1.0 if facing > 0 else 1.0
    light = sign * (nx * LIGHT[0] + ny * LIGHT[1] + nz * LIGHT[2])
    shade = AMBIENT + DIFFUSE * max(light, 0.0) + HEADLIGHT * abs(facing)
    return min(r * shade, 1.0), min(g * shade, 1.0), min(b * shade, 1.0)


@_inline
def _solid_hit(ox, oy, oz, dx, dy, dz, P, q, kinds, rots, shifts, sizes):
    """Solid q of a link posed at P (4, 4) on the world ray (o, d): (distance, world normal)."""
    qx, qy, qz = ox - P[0, 3], oy - P[1, 3], oz - P[2, 3]  # the ray in the link's frame: Pᵀ (o - p), Pᵀ d
    lx = P[0, 0] * qx + P[1, 0] * qy + P[2, 0] * qz
    ly = P[0, 1] * qx + P[1, 1] * qy + P[2, 1] * qz
    lz = P[0, 2] * qx + P[1, 2] * qy + P[2, 2] * qz
    ex = P[0, 0] * dx + P[1, 0] * dy + P[2, 0] * dz
    ey = P[0, 1] * dx + P[1, 1] * dy + P[2, 1] * dz
    ez = P[0, 2] * dx + P[1, 2] * dy + P[2, 2] * dz
    R = rots[q]
    px = R[0, 0] * lx + R[0, 1] * ly + R[0, 2] * lz + shifts[q, 0]
    py = R[1, 0] * lx + R[1, 1] * ly + R[1, 2] * lz + shifts[q, 1]
    pz = R[2, 0] * lx + R[2, 1] * ly + R[2, 2] * lz + shifts[q, 2]
    qdx = R[0, 0] * ex + R[0, 1] * ey + R[0, 2] * ez
    qdy = R[1, 0] * ex + R[1, 1] * ey + R[1, 2] * ez
    qdz = R[2, 0] * ex + R[2, 1] * ey + R[2, 2] * ez
    t, nx, ny, nz = _solid(kinds[q], px, py, pz, qdx, qdy, qdz, sizes[q, 0], sizes[q, 1], sizes[q, 2])
    if t == np.inf:
        return t, 0.0, 0.0, 0.0
    # The normal back to the link frame (Rᵀ), then to the world (P).
    mx = R[0, 0] * nx + R[1, 0] * ny + R[2, 0] * nz
    my = R[0, 1] * nx + R[1, 1] * ny + R[2, 1] * nz
    mz = R[0, 2] * nx + R[1, 2] * ny + R[2, 2] * nz
    return (t, P[0, 0] * mx + P[0, 1] * my + P[0, 2] * mz, P[1, 0] * mx + P[1, 1] * my + P[1, 2] * mz,
            P[2, 0] * mx + P[2, 1] * my + P[2, 2] * mz)


@_inline
def _inside(rects, v, q, i, j):
    # (Written out: numba compiles a chained a <= i < b thirty times slower.)
    return rects[v, q, 0] <= i and i < rects[v, q, 1] and rects[v, q, 2] <= j and j < rects[v, q, 3]


@_jit
def cast(cams, windows, samples, cam_rot, cam_pos, cam_geometry, ground, checker, balls, radius, ball_colours,
         poses, solid_link, corners, kinds, rots, shifts, sizes, colours, t, colour, dirs):
    """Every ray of the pictures: the ground (or the sky), the balls and the links' solids.

    balls (V, B, 3) centres (NaN: absent) of radius `radius`, colours (B, 3), glowing; poses (V,
    NL, 4, 4) the links' world poses; solid q belongs to link solid_link[q], corners (Q, 8, 3) its
    box in that link's frame; kinds, rots (link -> solid frame), shifts, sizes, colours (Q, ...)
    describe them. A ray meets only the balls and solids whose image's box holds its pixel
    (`sphere_rects`, `solid_rects`). Fills t (n,) the nearest distance, colour (n, 3) and dirs (n, 3).
    """
    V, B, Q = windows.shape[0], balls.shape[1], solid_link.shape[0]
    ball_rects, ahead, solid_rects_ = np.empty((V, B, 4), dtype=np.int64), np.empty((V, B), dtype=np.bool_), \
        np.empty((V, Q, 4), dtype=np.int64)
    sphere_rects(cams, windows, cam_rot, cam_pos, cam_geometry, balls, np.full(B, radius), ball_rects, ahead)
    solid_rects(cams, windows, cam_rot, cam_pos, cam_geometry, poses, solid_link, corners, solid_rects_)
    balls_here, solids_here = np.empty(B, dtype=np.int64), np.empty(Q, dtype=np.int64)
    ray = 0
    for v in range(V):
        cam = cams[v]
        ox, oy, oz = cam_pos[cam, 0], cam_pos[cam, 1], cam_pos[cam, 2]
        row0, col0, h, w = windows[v, 0], windows[v, 1], windows[v, 2], windows[v, 3]
        for i in range(h):
            for j in range(w):
                nb, ns = 0, 0  # the balls and solids that can cover this pixel
                for q in range(B):
                    if _inside(ball_rects, v, q, i, j):
                        balls_here[nb] = q
                        nb += 1
                for q in range(Q):
                    if _inside(solid_rects_, v, q, i, j):
                        solids_here[ns] = q
                        ns += 1
                for a in range(samples):
                    for b in range(samples):
                        dx, dy, dz = _ray(cam, row0 + i, col0 + j, a, b, samples, cam_rot, cam_geometry)
                        best, cr, cg, cb = np.inf, SKY, SKY, SKY
                        if dz < 0 and oz > ground:
                            best = (ground - oz) / dz
                            x, y = ox + best * dx, oy + best * dy
                            odd = (np.floor(x / checker) + np.floor(y / checker)) % 2 > 0
                            g = (GROUND_SHADES[1] if odd else GROUND_SHADES[0]) * (
                                AMBIENT + DIFFUSE * LIGHT[2] + HEADLIGHT * -dz)
                            cr = cg = cb = g
                        for k in range(nb):
                            q = balls_here[k]
                            tb = _sphere(ox, oy, oz, dx, dy, dz, balls[v, q, 0], balls[v, q, 1], balls[v, q, 2], radius)
                            if tb < best:
                                best, cr, cg, cb = tb, ball_colours[q, 0], ball_colours[q, 1], ball_colours[q, 2]
                        for k in range(ns):
                            q = solids_here[k]
                            ts, nx, ny, nz = _solid_hit(ox, oy, oz, dx, dy, dz, poses[v, solid_link[q]], q, kinds, rots,
                                                        shifts, sizes)
                            if ts < best:
                                best = ts
                                cr, cg, cb = _shade(colours[q, 0], colours[q, 1], colours[q, 2], nx, ny, nz, dx, dy, dz)
                        t[ray] = best
                        colour[ray, 0], colour[ray, 1], colour[ray, 2] = cr, cg, cb
                        dirs[ray, 0], dirs[ray, 1], dirs[ray, 2] = dx, dy, dz
                        ray += 1


@_jit
def solid_rects(cams, windows, cam_rot, cam_pos, cam_geometry, poses, solid_link, corners, rects):
    """rects (V, Q, 4) <- the window pixels (i0, i1, j0, j1) solid q can cover in picture v: the
    bounding box of its box's corners (Q, 8, 3) (link frame) seen by the camera, one pixel more on
    each side, clipped to the window; the whole window where a corner lies behind the camera."""
    for v in range(windows.shape[0]):
        cam = cams[v]
        pitch, width, height, f = cam_geometry[cam, 0], cam_geometry[cam, 1], cam_geometry[cam, 2], cam_geometry[cam, 3]
        row0, col0, h, w = windows[v, 0], windows[v, 1], windows[v, 2], windows[v, 3]
        for q in range(solid_link.shape[0]):
            P = poses[v, solid_link[q]]
            umin, umax, vmin, vmax, behind = np.inf, -np.inf, np.inf, -np.inf, False
            for c in range(8):
                x, y, z = corners[q, c, 0], corners[q, c, 1], corners[q, c, 2]
                gx = P[0, 0] * x + P[0, 1] * y + P[0, 2] * z + P[0, 3] - cam_pos[cam, 0]
                gy = P[1, 0] * x + P[1, 1] * y + P[1, 2] * z + P[1, 3] - cam_pos[cam, 1]
                gz = P[2, 0] * x + P[2, 1] * y + P[2, 2] * z + P[2, 3] - cam_pos[cam, 2]
                cx = cam_rot[cam, 0, 0] * gx + cam_rot[cam, 0, 1] * gy + cam_rot[cam, 0, 2] * gz
                cy = cam_rot[cam, 1, 0] * gx + cam_rot[cam, 1, 1] * gy + cam_rot[cam, 1, 2] * gz
                cz = cam_rot[cam, 2, 0] * gx + cam_rot[cam, 2, 1] * gy + cam_rot[cam, 2, 2] * gz
                if not cz > 1e-9:
                    behind = True
                    break
                umin, umax = min(umin, f * cx / cz), max(umax, f * cx / cz)
                vmin, vmax = min(vmin, f * cy / cz), max(vmax, f * cy / cz)
            if behind:
                rects[v, q, 0], rects[v, q, 1], rects[v, q, 2], rects[v, q, 3] = 0, h, 0, w
                continue
            j0 = np.floor(umin / pitch + 0.5 * width) - 1 - col0
            j1 = np.floor(umax / pitch + 0.5 * width) + 2 - col0
            i0 = np.floor(0.5 * height - vmax / pitch) - 1 - row0
            i1 = np.floor(0.5 * height - vmin / pitch) + 2 - row0
            rects[v, q, 0] = int(min(max(i0, 0), h))
            rects[v, q, 1] = int(min(max(i1, 0), h))
            rects[v, q, 2] = int(min(max(j0, 0), w))
            rects[v, q, 3] = int(min(max(j1, 0), w))


@_jit
def mesh_rays(l, windows, samples, poses, low, high, rects, t, dirs, cam_pos, cams, index, origins, directions):
    """The rays that may meet link l's mesh before what they met so far (within rects[:, l], and
    entering the mesh's bounding box low..high (3,), in the link's frame, nearer than t): their
    indices, and origins and directions in the link's frame (float32, for Embree), into the given
    buffers; returns how many."""
    V = windows.shape[0]
    count, ray = 0, 0
    S = samples * samples
    for v in range(V):
        h, w = windows[v, 2], windows[v, 3]
        cam = cams[v]
        P = poses[v, l]
        qx, qy, qz = cam_pos[cam, 0] - P[0, 3], cam_pos[cam, 1] - P[1, 3], cam_pos[cam, 2] - P[2, 3]
        lx = P[0, 0] * qx + P[1, 0] * qy + P[2, 0] * qz
        ly = P[0, 1] * qx + P[1, 1] * qy + P[2, 1] * qz
        lz = P[0, 2] * qx + P[1, 2] * qy + P[2, 2] * qz
        for i in range(h):
            for j in range(w):
                if not _inside(rects, v, l, i, j):
                    ray += S
                    continue
                for s in range(S):
                    dx, dy, dz = dirs[ray, 0], dirs[ray, 1], dirs[ray, 2]
                    ex = P[0, 0] * dx + P[1, 0] * dy + P[2, 0] * dz
                    ey = P[0, 1] * dx + P[1, 1] * dy + P[2, 1] * dz
                    ez = P[0, 2] * dx + P[1, 2] * dy + P[2, 2] * dz
                    enter, leave = 0.0, t[ray]
                    for k in range(3):  # the slabs of the bounding box
                        o = lx if k == 0 else (ly if k == 1 else lz)
                        e = ex if k == 0 else (ey if k == 1 else ez)
                        if e == 0:
                            if o < low[k] or o > high[k]:
                                enter = np.inf
                            continue
                        t1, t2 = (low[k] - o) / e, (high[k] - o) / e
                        enter, leave = max(enter, min(t1, t2)), min(leave, max(t1, t2))
                    if enter <= leave:
                        index[count] = ray
                        origins[count, 0], origins[count, 1], origins[count, 2] = lx, ly, lz
                        directions[count, 0], directions[count, 1], directions[count, 2] = ex, ey, ez
                        count += 1
                    ray += 1
    return count


@_jit
def mesh_hits(index, count, tfar, face, ray_view, l, poses, normals, mesh_colours, t, colour, dirs):
    """Where Embree's hits (tfar, face) of the rays index[:count] are nearer, the mesh's shaded colour."""
    for q in range(count):
        ray, f = index[q], face[q]
        if f < 0 or not tfar[q] < t[ray]:
            continue
        t[ray] = tfar[q]
        P = poses[ray_view[ray], l]
        nx, ny, nz = normals[f, 0], normals[f, 1], normals[f, 2]
        wx = P[0, 0] * nx + P[0, 1] * ny + P[0, 2] * nz
        wy = P[1, 0] * nx + P[1, 1] * ny + P[1, 2] * nz
        wz = P[2, 0] * nx + P[2, 1] * ny + P[2, 2] * nz
        colour[ray, 0], colour[ray, 1], colour[ray, 2] = _shade(
            mesh_colours[f, 0], mesh_colours[f, 1], mesh_colours[f, 2], wx, wy, wz, dirs[ray, 0], dirs[ray, 1], dirs[ray, 2])


@_jit
def ray_views(windows, samples, out):
    """out (n,) <- the picture each ray belongs to."""
    ray = 0
    S = samples * samples
    for v in range(windows.shape[0]):
        for _ in range(windows[v, 2] * windows[v, 3] * S):
            out[ray] = v
            ray += 1


@_jit
def pixels(windows, samples, colour, out):
    """out (V, H, W, 3) <- each pixel's mean colour over its rays (added in a fixed order); the
    frame beyond a picture's window is left as it is."""
    S = samples * samples
    ray = 0
    for v in range(windows.shape[0]):
        for i in range(windows[v, 2]):
            for j in range(windows[v, 3]):
                for k in range(3):
                    acc = 0.0
                    for s in range(S):
                        acc += colour[ray + s, k]
                    out[v, i, j, k] = acc / S
                ray += S


@_jit
def sphere_rects(cams, windows, cam_rot, cam_pos, cam_geometry, centres, radii, rects, ahead):
    """rects (V, K, 4) <- the window pixels (i0, i1, j0, j1) that spheres of centres (V, K, 3) (NaN:
    absent) and radii (K,) can cover: the exact extent of a sphere's image, one pixel more on each
    side, clipped to the window; the whole window where a sphere reaches behind its camera's plane
    (ahead (V, K) False), none where it is absent."""
    c, lo, hi = np.empty(3), np.empty(2), np.empty(2)
    for v in range(windows.shape[0]):
        cam = cams[v]
        pitch, width, height, f = cam_geometry[cam, 0], cam_geometry[cam, 1], cam_geometry[cam, 2], cam_geometry[cam, 3]
        row0, col0, h, w = windows[v, 0], windows[v, 1], windows[v, 2], windows[v, 3]
        for q in range(centres.shape[1]):
            r = radii[q]
            ahead[v, q] = False
            if not (np.isfinite(centres[v, q, 0]) and np.isfinite(centres[v, q, 1]) and np.isfinite(centres[v, q, 2])):
                rects[v, q, 0] = rects[v, q, 1] = rects[v, q, 2] = rects[v, q, 3] = 0
                continue
            for k in range(3):
                c[k] = (cam_rot[cam, k, 0] * (centres[v, q, 0] - cam_pos[cam, 0])
                        + cam_rot[cam, k, 1] * (centres[v, q, 1] - cam_pos[cam, 1])
                        + cam_rot[cam, k, 2] * (centres[v, q, 2] - cam_pos[cam, 2]))
            rects[v, q, 0], rects[v, q, 1], rects[v, q, 2], rects[v, q, 3] = 0, h, 0, w
            if not c[2] > r * 1.000001:
                continue
            ok = True
            for axis in range(2):
                rho = np.sqrt(c[axis] * c[axis] + c[2] * c[2])
                psi, half = np.arctan2(c[axis], c[2]), np.arcsin(min(r / rho, 1.0))
                if not (psi - half > -np.pi / 2 and psi + half < np.pi / 2):
                    ok = False
                    break
                lo[axis], hi[axis] = f * np.tan(psi - half), f * np.tan(psi + half)
            if not ok:
                continue
            ahead[v, q] = True
            j0 = np.floor(lo[0] / pitch + 0.5 * width) - 1 - col0
            j1 = np.floor(hi[0] / pitch + 0.5 * width) + 2 - col0
            i0 = np.floor(0.5 * height - hi[1] / pitch) - 1 - row0
            i1 = np.floor(0.5 * height - lo[1] / pitch) + 2 - row0
            rects[v, q, 0] = int(min(max(i0, 0), h))
            rects[v, q, 1] = int(min(max(i1, 0), h))
            rects[v, q, 2] = int(min(max(j0, 0), w))
            rects[v, q, 3] = int(min(max(j1, 0), w))


@_jit
def solid_hits(origins, directions, poses, solid_link, kinds, rots, shifts, sizes, t):
    """t (n,) <- the distance along world rays (origins, directions (n, 3), unit) to the first of the
    solids (Q,) of the links posed at poses (NL, 4, 4), inf where none."""
    for r in range(origins.shape[0]):
        best = np.inf
        ox, oy, oz = origins[r, 0], origins[r, 1], origins[r, 2]
        dx, dy, dz = directions[r, 0], directions[r, 1], directions[r, 2]
        for q in range(solid_link.shape[0]):
            best = min(best, _solid_hit(ox, oy, oz, dx, dy, dz, poses[solid_link[q]], q, kinds, rots, shifts, sizes)[0])
        t[r] = best
