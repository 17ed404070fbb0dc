"""A plain NumPy implementation of the book's rule for the 3-joint arm, as a speed yardstick.

Written the straightforward way (hand-coded forward kinematics, one network, no batching), it is
what `vmc bench` compares the library's learner against. It is not used for learning anywhere.
"""

from __future__ import annotations

import numpy as np

from ..world.cameras import BOOK_CAMERAS
from .lattice import squared_lattice_distances


class PlainLearner:
    def __init__(self, seed: int = 0, lengths=(0.13, 0.31, 0.33), shape=(7, 12, 4)):
        self.rng = np.random.default_rng(seed)
        self.l1, self.l2, self.l3 = lengths
        self.cams = BOOK_CAMERAS.cameras
        self.d2 = squared_lattice_distances(shape)
        n = self.d2.shape[0]
        lo, hi = np.array([0.1, -0.35, 0.0]), np.array([0.5, 0.35, 0.23])
        self.lo, self.size = lo, hi - lo
        u = self.see(lo + self.rng.random((1000, 3)) * self.size)
        self.w = u.min(0) + self.rng.random((n, 4)) * (u.max(0) - u.min(0))
        self.theta = np.column_stack([self.rng.uniform(-1.2, 1.2, n), self.rng.uniform(-0.5, 1.5, n),
                                      self.rng.uniform(0.5, 2.8, n)])
        self.A = self.rng.uniform(-1, 1, (n, 3, 4))
        self.t = 0

    def fk(self, th):
        t1, t2, t3 = th[..., 0], th[..., 1], th[..., 2]
        r = self.l2 * np.sin(t2) + self.l3 * np.sin(t2 + t3)
        z = self.l1 + self.l2 * np.cos(t2) + self.l3 * np.cos(t2 + t3)
        return np.stack([r * np.cos(t1), r * np.sin(t1), z], -1)

    def see(self, p):
        out = []
        for cam in self.cams:
            pc = (p - cam.position) @ cam.rotation.T
            out.append(cam.focal_length * pc[..., :2] / pc[..., 2:3])
        return np.concatenate(out, -1)

    def step(self):
        t, tm = self.t, 10000.0
        eps = 1.0 * (0.005 / 1.0) ** (t / tm)
        eps_o = 0.9 * (0.5 / 0.9) ** (t / tm)
        sig = 3.0 * (0.1 / 3.0) ** (t / tm)
        sig_o = 2.0 * (0.05 / 2.0) ** (t / tm)
        x = self.lo + self.rng.random(3) * self.size
        u = self.see(x)
        s = np.argmin(((self.w - u) ** 2).sum(1))
        A_s = self.A[s]
        th_i = self.theta[s] + A_s @ (u - self.w[s])
        v_i = self.see(self.fk(th_i))
        th_f = th_i + A_s @ (u - v_i)
        v_f = self.see(self.fk(th_f))
        h = np.exp(-self.d2[s] / (2 * sig ** 2))
        self.w += eps * h[:, None] * (u - self.w)
        dv = v_f - v_i
        th_star = self.theta[s] + A_s @ (u - v_i)
        A_star = A_s + np.outer(A_s @ (u - v_f), dv) / (dv @ dv)
        h2 = eps_o * np.exp(-self.d2[s] / (2 * sig_o ** 2))
        self.theta += h2[:, None] * (th_star - self.theta)
        self.A += h2[:, None, None] * (A_star - self.A)
        self.t += 1
