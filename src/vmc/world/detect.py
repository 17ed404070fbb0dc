"""The detector: a ball of a known colour found in a camera's pixels, and nothing else.

It reads only pictures (RGB in [0, 1], as a camera delivers them; here vmc.world.render makes
them) and the colour it looks for, and reports the ball's sub-pixel centroid in the sensor's
pixel coordinates, or "not seen".

- Score: how much of the colour a pixel holds. For a colour whose channels are 0 or 1 (green,
  magenta) it is the least of its lit channels minus the most of its dark ones: 1 for the colour
  itself, 0 for every grey, negative for the arm's other colours; a pixel the ball covers by a
  fraction c in front of grey scores c.
- The blob: pixels scoring above 1/2, joined to their 8 neighbours (scipy.ndimage.label), grown
  by one pixel to take in its soft edge (a pixel next to a blob joins it, the blob of the highest
  label where it touches two, as scipy.ndimage.grey_dilation would make it); of several, the one
  of most weight. Each pixel weighs its score, clipped to [0, 1].
- Not seen: no blob; a blob of less than `min_area` pixels' weight (too small, or mostly hidden);
  a blob touching the sensor's border (cut by it: its centroid would be wrong).
- The centroid: Σ w (column + ½) / Σ w and Σ w (row + ½) / Σ w over the blob, as
  scipy.ndimage.center_of_mass computes it, the sums taken in the pictures' row order (compiled:
  one pass over the pixels), so that a picture gives the same centroid whatever other pictures
  are detected with it, and a window of a sensor the same as the whole sensor.
"""

from __future__ import annotations

import numba
import numpy as np

HALF = 0.5  # a pixel belongs to a blob's core above this score
_BESIDE = np.zeros((3, 3, 3), dtype=bool)
_BESIDE[1] = True  # 8 neighbours within a picture, none across pictures of a stack


def score(pictures: np.ndarray, colour: np.ndarray) -> np.ndarray:
    """How much of `colour` (channels 0 or 1) each pixel (..., 3) holds: (...,) in [-1, 1]."""
    lit = [k for k in range(3) if colour[k] > 0.5]
    dark = [k for k in range(3) if colour[k] <= 0.5]
    if not lit or not dark:
        raise ValueError(f"the detector's colour must have lit and dark channels, got {np.asarray(colour).tolist()}")
    low = pictures[..., lit[0]] if len(lit) == 1 else np.minimum(pictures[..., lit[0]], pictures[..., lit[1]])
    high = pictures[..., dark[0]] if len(dark) == 1 else np.maximum(pictures[..., dark[0]], pictures[..., dark[1]])
    return low - high


def detect(pictures: np.ndarray, colour: np.ndarray, origins: np.ndarray, sensor: tuple[int, int],
           min_area: float) -> tuple[np.ndarray, np.ndarray]:
    """The ball of `colour` in each of V pictures (V, H, W, 3).

    origins (V, 2): (row, column) of each picture's top-left pixel on the sensor; sensor (rows,
    columns): the sensor's size, whose outermost pixels are its border. (Pictures of different
    sizes share a frame: what lies beyond one's own pixels must score 0 or less, e.g. black.)
    Returns centroids (V, 2) as (column, row) sensor pixel coordinates (NaN: not seen) and the
    blobs' weights (V,) in pixels (0: no blob).
    """
    from scipy import ndimage

    V = pictures.shape[0]
    s = score(pictures, colour)
    labels, count = ndimage.label(s > HALF, structure=_BESIDE)
    centroids, weight = np.full((V, 2), np.nan), np.zeros(V)
    if count:
        _blobs(s, labels, count, np.ascontiguousarray(origins, dtype=np.int64), sensor[0], sensor[1], float(min_area),
               centroids, weight)
    return centroids, weight


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _blobs(s, labels, count, origins, rows, cols, min_area, centroids, weight):
    """Per blob (grown by one pixel) its weight, weighted column and row sums and whether it touches
    the border, in one pass in row order; then per picture its heaviest blob (the first in row order
    among equals)."""
    total, sum_col, sum_row = np.zeros(count + 1), np.zeros(count + 1), np.zeros(count + 1)
    cut, picture = np.zeros(count + 1, dtype=np.bool_), np.full(count + 1, -1)
    V, H, W = s.shape
    for v in range(V):
        for i in range(H):
            row = origins[v, 0] + i
            for j in range(W):
                lab = labels[v, i, j]
                if lab == 0:  # the grown ring: the highest label among the 8 neighbours
                    for a in range(max(i - 1, 0), min(i + 2, H)):
                        for b in range(max(j - 1, 0), min(j + 2, W)):
                            lab = max(lab, labels[v, a, b])
                    if lab == 0:
                        continue
                w = min(max(s[v, i, j], 0.0), 1.0)
                col = origins[v, 1] + j
                total[lab] += w
                sum_col[lab] += w * (col + 0.5)
                sum_row[lab] += w * (row + 0.5)
                picture[lab] = v
                if w > 0 and (row == 0 or row == rows - 1 or col == 0 or col == cols - 1):
                    cut[lab] = True
    best = np.zeros(V, dtype=np.int64)
    for lab in range(1, count + 1):
        v = picture[lab]
        if v >= 0 and (best[v] == 0 or total[lab] > total[best[v]]):
            best[v] = lab
    for v in range(V):
        lab = best[v]
        if lab == 0:
            continue
        weight[v] = total[lab]
        if not cut[lab] and total[lab] >= min_area:
            centroids[v, 0] = sum_col[lab] / total[lab]
            centroids[v, 1] = sum_row[lab] / total[lab]
