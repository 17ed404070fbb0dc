"""A learned serial chain seen by two pinhole cameras: the self-model's form, fitted from moves.

The form is what the learner assumes of its body and its eyes; the numbers are fitted from its own
moves (vmc.beyond.self_model). The hand of a serial chain sits at

    X(θ) = O_1 J(θ_1) O_2 J(θ_2) ... O_L J(θ_L) x_tip,

O_j a rigid offset (rotation R_j, translation t_j), J(θ) a turn by θ about the offset's z axis
(or a slide by θ along it: the learner knows which joints slide, its commands say so), x_tip the
hand in the last joint's frame; and camera c (a 3 × 4 projective matrix P_c) sees it at
(n_0, n_1) / n_2 with n = P_c (X, 1). That is 6 numbers per joint, 3 for the tip and 12 per camera,
in an arbitrary frame and scale (the frame, each joint's turn about and slide along its own axis and
each camera's scale are free: a gauge, 2L + 9 numbers that change nothing the cameras see; a
sliding joint fixes the scale, its command being a length). No
segment length, camera pose or 3-D position is given: the fit finds a chain and cameras that see
the hand where the cameras did, and any such chain predicts every other command's image.

The fit (`fit`) minimises the squared image error of the remembered moves (the geometric error:
with Gaussian image noise, the most likely chain) by Levenberg-Marquardt from the last fit's
numbers. From nothing it starts with affine cameras eliminated by linear least squares (variable
projection: only the chain is searched, which from a random chain finds the same minimum in every
start tried on the 3-, 5-, 6- and 7-joint arms), then frees the cameras' perspective.

Shapes: L joints; a chain is (rot (L, 3, 3), shift (L, 3), tip (3,), cams (2, 3, 4)); M moves.
Images are the learner's, centred and scaled (vmc.beyond.self_model), so that every coordinate
counts alike and the numbers stay near 1.
"""

from __future__ import annotations

import numpy as np

# Levenberg-Marquardt: the damping's start and floor; a fit ends when a step gains less than
# _CONVERGED of the cost, when _REJECTED trial steps in a row fail to lower it, or when the rms image
# error is down to _FLOOR (the arithmetic's: nothing left to fit).
_DAMPING, _DAMPING_MIN, _CONVERGED, _REJECTED, _FLOOR = 1e-3, 1e-12, 1e-8, 8, 1e-13


def n_params(L: int) -> int:
    """The chain's numbers: 6 per joint, 3 for the tip, 12 per camera."""
    return 6 * L + 3 + 24


def n_free(L: int) -> int:
    """The numbers the images determine: n_params less the gauge (2 per joint, 7 for the frame and
    its scale, 1 per camera's scale)."""
    return n_params(L) - (2 * L + 9)


def rotation(w: np.ndarray) -> np.ndarray:
    """exp([w]x) (3, 3) by Rodrigues' formula (a turn by |w| about w)."""
    angle = float(np.sqrt(w @ w))
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if angle < 1e-12:
        return np.eye(3) + K
    return np.eye(3) + (np.sin(angle) / angle) * K + ((1 - np.cos(angle)) / angle ** 2) * (K @ K)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b over the last axis (np.cross's numbers, without its overhead: this runs per joint)."""
    a0, a1, a2, b0, b1, b2 = a[..., 0], a[..., 1], a[..., 2], b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0], out[..., 1], out[..., 2] = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    return out


def forward(rot, shift, tip, prismatic, theta, derivatives: bool = False, params: bool = False):
    """The hand X (..., 3) for commands theta (..., L); rot (..., L, 3, 3), shift (..., L, 3) and
    tip (..., 3) broadcast against theta's leading axes.

    derivatives: also dX/dθ (..., 3, L). params (one chain, theta (M, L)): also dX/d(the chain's
    6L + 3 numbers) (M, 3, 6L + 3), each offset moved by a small turn ω and shift δ in the frame
    before it (O_j <- (exp([ω]x) R_j, exp([ω]x) t_j + δ)) and the tip by δ.
    """
    L = theta.shape[-1]
    batch = np.broadcast_shapes(theta.shape[:-1], rot.shape[:-3])
    R = np.broadcast_to(np.eye(3), batch + (3, 3))
    p = np.zeros(batch + (3,))
    origins, axes, before = [], [], []
    for j in range(L):
        before.append((R, p))
        p = p + (R @ shift[..., j, :, None])[..., 0]
        R = R @ rot[..., j, :, :]
        axis = R[..., :, 2]
        origins.append(p)
        axes.append(axis)
        x = theta[..., j, None]
        if prismatic[j]:
            p = p + axis * x
        else:
            c, s = np.cos(x), np.sin(x)
            R = np.stack([c * R[..., :, 0] + s * R[..., :, 1], c * R[..., :, 1] - s * R[..., :, 0], axis], -1)
    X = p + (R @ tip[..., :, None])[..., 0]
    out = [X]
    if derivatives:
        d = [axes[j] if prismatic[j] else _cross(axes[j], X - origins[j]) for j in range(L)]
        out.append(np.stack(d, -1))
    if params:
        d = np.empty(X.shape[:-1] + (3, 6 * L + 3))
        for j, (Rb, pb) in enumerate(before):
            Rb = np.broadcast_to(Rb, X.shape[:-1] + (3, 3))
            for c in range(3):  # a turn about the c-th axis of the frame before O_j
                d[..., :, 6 * j + c] = _cross(Rb[..., :, c], X - pb)
            d[..., :, 6 * j + 3:6 * j + 6] = Rb
        d[..., :, 6 * L:] = R
        out.append(d)
    return out[0] if len(out) == 1 else tuple(out)


def project(cams, X, derivatives: bool = False, params: bool = False):
    """Both cameras' images (..., 4) of points X (..., 3); cams (..., 2, 3, 4) broadcast.

    derivatives: also d image / dX (..., 4, 3); params: also d image / d(cams' 24 numbers) (..., 4, 24).
    """
    Xh = np.concatenate([X, np.ones(X.shape[:-1] + (1,))], -1)
    n = (cams @ Xh[..., None, :, None])[..., 0]  # (..., 2, 3): numerators and depths
    depth = n[..., 2:3]
    image = n[..., :2] / depth  # (..., 2, 2)
    out = [image.reshape(image.shape[:-2] + (4,))]
    if derivatives:
        dX = (cams[..., :2, :3] - image[..., :, None] * cams[..., 2:3, :3]) / depth[..., None]
        out.append(dX.reshape(dX.shape[:-3] + (4, 3)))
    if params:
        dP = np.zeros(X.shape[:-1] + (4, 24))
        for c in range(2):
            for i in range(2):
                row = 2 * c + i
                dP[..., row, 12 * c + 4 * i:12 * c + 4 * i + 4] = Xh / depth[..., c, :]
                dP[..., row, 12 * c + 8:12 * c + 12] = -image[..., c, i, None] * Xh / depth[..., c, :]
        out.append(dP)
    return out[0] if len(out) == 1 else tuple(out)


class Chain:
    """One network's chain and cameras: rot (L, 3, 3), shift (L, 3), tip (3,), cams (2, 3, 4)."""

    def __init__(self, rot, shift, tip, cams, prismatic):
        self.rot, self.shift, self.tip, self.cams = rot, shift, tip, cams
        self.prismatic = np.asarray(prismatic, dtype=bool)

    @classmethod
    def random(cls, rng: np.random.Generator, prismatic) -> "Chain":
        """A random chain (turns uniform-ish, offsets and tip of size ~1) with no cameras yet."""
        L = len(prismatic)
        rot = np.stack([rotation(2.0 * rng.standard_normal(3)) for _ in range(L)])
        return cls(rot, rng.standard_normal((L, 3)), rng.standard_normal(3), np.zeros((2, 3, 4)), prismatic)

    def images(self, theta: np.ndarray) -> np.ndarray:
        return project(self.cams, forward(self.rot, self.shift, self.tip, self.prismatic, theta))

    def moved(self, delta: np.ndarray, cameras: bool = True) -> "Chain":
        """The chain moved by delta (6L + 3 chain numbers, then 24 camera ones if `cameras`);
        each camera kept at unit size (its scale is free)."""
        L = len(self.prismatic)
        rot, shift = np.empty_like(self.rot), np.empty_like(self.shift)
        for j in range(L):
            E = rotation(delta[6 * j:6 * j + 3])
            rot[j], shift[j] = E @ self.rot[j], E @ self.shift[j] + delta[6 * j + 3:6 * j + 6]
        cams = self.cams
        if cameras:
            cams = self.cams + delta[6 * L + 3:].reshape(2, 3, 4)
            cams = cams / np.sqrt((cams * cams).sum(axis=(1, 2), keepdims=True))
        return Chain(rot, shift, self.tip + delta[6 * L:6 * L + 3], cams, self.prismatic)

    def normalised(self, theta: np.ndarray) -> "Chain":
        """The same images from a chain whose hands at `theta` are centred on 0 with unit spread
        (the gauge: keeps the numbers near 1 however the fits wander). A sliding joint moves the
        hand by its command along a unit axis, so it fixes the chain's scale: then only centred."""
        X = forward(self.rot, self.shift, self.tip, self.prismatic, theta)
        centre = X.mean(0)
        size = 1.0 if self.prismatic.any() else float(np.sqrt(((X - centre) ** 2).sum(-1).mean()))
        if not np.isfinite(size) or size <= 0 or not np.isfinite(centre).all():
            return self
        shift = self.shift / size
        shift[0] = (self.shift[0] - centre) / size
        frame = np.eye(4)  # X = size X' + centre, so P (X, 1) = P frame (X', 1)
        frame[:3, :3] *= size
        frame[:3, 3] = centre
        cams = self.cams @ frame
        cams = cams / np.sqrt((cams * cams).sum(axis=(1, 2), keepdims=True))
        return Chain(self.rot, shift, self.tip / size, cams, self.prismatic)

    def residuals(self, theta, v, jacobian: bool = False):
        """Image errors (4M,) of the moves (theta (M, L), seen at v (M, 4)); with jacobian, also
        their derivatives by the chain's and cameras' numbers (4M, 6L + 27)."""
        if not jacobian:
            return (self.images(theta) - v).reshape(-1)
        X, dX = forward(self.rot, self.shift, self.tip, self.prismatic, theta, params=True)
        image, dimage, dcams = project(self.cams, X, derivatives=True, params=True)
        J = np.concatenate([dimage @ dX, dcams], -1)
        return (image - v).reshape(-1), J.reshape(-1, J.shape[-1])


def _affine(chain: Chain, theta, v, jacobian: bool):
    """Variable projection with affine cameras: the best images linear in (X, 1), the errors left
    (4M,), and (jacobian) their derivatives by the chain's numbers (Kaufman's form), and the
    cameras' numbers (4, 4)."""
    if jacobian:
        X, dX = forward(chain.rot, chain.shift, chain.tip, chain.prismatic, theta, params=True)
    else:
        X = forward(chain.rot, chain.shift, chain.tip, chain.prismatic, theta)
    D = np.concatenate([X, np.ones((len(X), 1))], -1)
    C = np.linalg.lstsq(D, v, rcond=None)[0]
    r = (D @ C - v).reshape(-1)
    if not jacobian:
        return r, None, C
    Q = np.linalg.qr(D)[0]
    dD = np.einsum("mip,ic->mcp", dX, C[:3])  # (M, 4, p): d(D C)/d chain
    flat = dD.reshape(len(X), -1)
    flat -= Q @ (Q.T @ flat)  # the part the cameras cannot follow
    return r, dD.reshape(-1, dD.shape[-1]), C


def _levenberg_marquardt(chain: Chain, cost_of, iterations: int, cameras: bool):
    """Up to `iterations` damped Gauss-Newton steps of chain; cost_of(chain, jacobian) -> (errors,
    their Jacobian or None, extra). Returns (chain, cost, extra)."""
    r, J, extra = cost_of(chain, False)
    cost = float(r @ r)
    if cost <= _FLOOR ** 2 * len(r) or not iterations:  # nothing to fit (its derivatives not needed)
        return chain, cost, extra
    r, J, extra = cost_of(chain, True)
    damping = _DAMPING
    for _ in range(iterations):
        if cost <= _FLOOR ** 2 * len(r):
            break
        H, g = J.T @ J, J.T @ r
        scale = np.diag(H) + 1e-9 * np.trace(H) / len(H) + 1e-300  # the gauge's directions damped too
        for _ in range(_REJECTED):
            try:
                step = -np.linalg.solve(H + damping * np.diag(scale), g)
            except np.linalg.LinAlgError:
                damping *= 4
                continue
            trial = chain.moved(step if cameras else np.concatenate([step, np.zeros(24)]), cameras)
            r2 = cost_of(trial, False)[0]
            cost2 = float(r2 @ r2)
            if np.isfinite(cost2) and cost2 < cost:
                break
            damping *= 4
        else:
            break
        gain = cost - cost2
        chain, cost = trial, cost2
        r, J, extra = cost_of(chain, True)
        damping = max(damping / 3, _DAMPING_MIN)
        if gain <= _CONVERGED * cost2:
            break
    return chain, cost, extra


def start(rng: np.random.Generator, prismatic, theta, v, iterations: int = 100) -> Chain:
    """A chain and cameras from nothing: a random chain, fitted with affine cameras (variable
    projection), then the cameras of that fit with perspective free (`fit` takes it on)."""
    chain = Chain.random(rng, prismatic)
    chain, _, C = _levenberg_marquardt(chain, lambda ch, jac: _affine(ch, theta, v, jac), iterations, cameras=False)
    cams = np.zeros((2, 3, 4))
    for c in range(2):
        cams[c, :2, :3] = C[:3, 2 * c:2 * c + 2].T
        cams[c, :2, 3] = C[3, 2 * c:2 * c + 2]
        cams[c, 2, 3] = 1.0
    cams /= np.sqrt((cams * cams).sum(axis=(1, 2), keepdims=True))
    return Chain(chain.rot, chain.shift, chain.tip, cams, chain.prismatic)


def fit(chain: Chain, theta: np.ndarray, v: np.ndarray, iterations: int) -> tuple[Chain, float]:
    """Levenberg-Marquardt on the moves' image errors from `chain`: (the chain, normalised, and
    the sum of squared errors)."""
    def cost_of(ch: Chain, jacobian: bool):
        return (*ch.residuals(theta, v, True), None) if jacobian else (ch.residuals(theta, v), None, None)

    chain, cost, _ = _levenberg_marquardt(chain, cost_of, iterations, cameras=True)
    return chain.normalised(theta), cost


def fit_afresh(rng: np.random.Generator, prismatic, theta, v, starts: int, good: float,
               iterations: int = 100) -> tuple[Chain | None, float]:
    """`fit` from random chains (`start`), up to `starts` of them, until one's rms image error is at
    most `good`: (the best chain, its sum of squared errors). A start can end in a poor local
    minimum (about one in three for a 7-joint arm fitted to 30 moves); another start is cheap."""
    best, cost = None, np.inf
    for _ in range(starts):
        trial, trial_cost = fit(start(rng, prismatic, theta, v, iterations), theta, v, iterations)
        if trial_cost < cost:
            best, cost = trial, trial_cost
        if cost <= good * good * v.size:
            break
    return best, cost
