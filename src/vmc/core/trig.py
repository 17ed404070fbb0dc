"""Sine and cosine by fdlibm's polynomials, for the compiled code (vmc.model.kernel, vmc.beyond.rapid_kernel).

Plain Python arithmetic that numba compiles where it is used (this module imports neither numba nor
anything of vmc): (sin x, cos x) after reduction of x by π/2 (a three-part π/2), within an ulp or two
of libm for |x| < SINCOS_LIMIT, about twice as fast, and without branches, so that a loop over many
joint angles becomes vector instructions. The compiled code calls libm beyond the limit.
"""

from __future__ import annotations

import numpy as np

_S = (-1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
      2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10)
_C = (4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
      -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11)
_PIO2 = (1.57079632673412561417e+00, 6.07710050630396597660e-11, 2.02226624879595063154e-21)
SINCOS_LIMIT = 1e5


def sincos_reduced(x):
    """(sin x, cos x) for |x| < SINCOS_LIMIT (NaN for NaN), without branches."""
    n = (x * 0.63661977236758134308 + 6755399441055744.0) - 6755399441055744.0  # rint (1.5 · 2^52), inlined
    y = ((x - n * _PIO2[0]) - n * _PIO2[1]) - n * _PIO2[2]
    z = y * y
    sin = y + y * z * (_S[0] + z * (_S[1] + z * (_S[2] + z * (_S[3] + z * (_S[4] + z * _S[5])))))
    cos = 1.0 - 0.5 * z + z * z * (_C[0] + z * (_C[1] + z * (_C[2] + z * (_C[3] + z * (_C[4] + z * _C[5])))))
    q = np.int64(n if n == n else 0.0) & 3  # the quadrant
    odd = (q & 1) != 0
    s, c = cos if odd else sin, sin if odd else cos
    return -s if (q & 2) != 0 else s, -c if ((q + 1) & 2) != 0 else c
