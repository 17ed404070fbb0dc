"""A self-model fitted from experience: where the cameras see the hand for any command (issue 15).

Every move the learner makes is an exact example (θ_j, v_j) of its camera-space forward map
v = f(θ). That map has a known *form*, though not known numbers: the hand of a serial chain sits at
a sum of products of one factor per joint — (1, cos θ_j, sin θ_j) for a joint that turns, (1, θ_j)
for one that slides — and a pinhole camera divides one linear function of the hand's position by
another. So, with φ(θ) (F,) the tensor product of those factors, each camera c sees

    (p_c, q_c) = (a_c · φ(θ), b_c · φ(θ)) / (d_c · φ(θ)),

and every seen move gives two equations linear in z_c = (a_c, b_c, d_c) (3F,):
a_c·φ − p_c d_c·φ = 0 and b_c·φ − q_c d_c·φ = 0 (the direct linear transform of camera
calibration, with the arm's features in place of a point's coordinates). z_c is the eigenvector of
the smallest eigenvalue of the decaying sum of the equations' outer products, the Gram matrix G_c
(3F, 3F), which is all the model keeps: a few thousand numbers per camera, whatever the number of
moves. Nothing here uses a segment length, a camera pose or a 3-D position — only the commanded
angles, the images, and which joints turn or slide (which the learner's own commands tell it).

Image coordinates are centred and scaled (`centre`, `scale` per coordinate, from where the
learner's first targets were seen) before they enter G, for a well-conditioned eigenproblem.
An arm whose chain angles are not the commands themselves (mimic joints) is outside this form; its
model simply predicts badly, and the learner, which checks every prediction (vmc.beyond.rapid), ignores it.

Shapes: K networks, L joints, F = 3^(turning joints) · 2^(sliding ones) features.
"""

from __future__ import annotations

import numpy as np

from ..core.threads import per_network


def n_features(prismatic: np.ndarray) -> int:
    """F for joints that slide where `prismatic` (L,) is True and turn elsewhere."""
    return int(np.prod([2 if p else 3 for p in prismatic]))


def _factors(theta: np.ndarray, prismatic: np.ndarray):
    """Per joint, its factors (..., 3 or 2) and their derivatives by θ_j."""
    out = []
    for j, slides in enumerate(prismatic):
        x = theta[..., j]
        one, zero = np.ones_like(x), np.zeros_like(x)
        if slides:
            out.append((np.stack([one, x], -1), np.stack([zero, one], -1)))
        else:
            c, s = np.cos(x), np.sin(x)
            out.append((np.stack([one, c, s], -1), np.stack([zero, -s, c], -1)))
    return out


def _outer(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a[..., :, None] * b[..., None, :]).reshape(a.shape[:-1] + (-1,))


def features(theta: np.ndarray, prismatic: np.ndarray, derivatives: bool = False):
    """φ(θ) (..., F) for θ (..., L); with derivatives, also dφ/dθ (..., L, F)."""
    factors = _factors(np.asarray(theta, dtype=float), prismatic)
    phi = factors[0][0]
    for f, _ in factors[1:]:
        phi = _outer(phi, f)
    if not derivatives:
        return phi
    rows = []
    for j in range(len(factors)):
        d = factors[0][1] if j == 0 else factors[0][0]
        for i in range(1, len(factors)):
            d = _outer(d, factors[i][1] if i == j else factors[i][0])
        rows.append(d)
    return phi, np.stack(rows, -2)


def gram_update(gram: np.ndarray, phi: np.ndarray, v: np.ndarray, weight: np.ndarray) -> None:
    """Add one move per network to G in place: gram (K, 2, 3F, 3F), phi (K, F), v (K, 4) the
    normalised images, weight (K,) (0 for a move not to learn from; its v may be NaN)."""
    K, F = phi.shape
    v = np.where(weight[:, None] > 0, v, 0.0)
    pp = phi[:, :, None] * phi[:, None, :] * weight[:, None, None]  # (K, F, F)
    for c in range(2):
        p, q = v[:, 2 * c], v[:, 2 * c + 1]
        g = gram[:, c]
        g[:, :F, :F] += pp
        g[:, F:2 * F, F:2 * F] += pp
        g[:, :F, 2 * F:] -= p[:, None, None] * pp
        g[:, 2 * F:, :F] -= p[:, None, None] * pp
        g[:, F:2 * F, 2 * F:] -= q[:, None, None] * pp
        g[:, 2 * F:, F:2 * F] -= q[:, None, None] * pp
        g[:, 2 * F:, 2 * F:] += (p * p + q * q)[:, None, None] * pp


def fit(gram: np.ndarray) -> np.ndarray:
    """The model's coefficients z (K, 2, 3, F) from G (K, 2, 3F, 3F): per camera, the rows a, b, d."""
    K, C, n, _ = gram.shape
    scale = np.maximum(np.abs(gram).max(axis=(-1, -2), keepdims=True), 1e-300)
    z = np.empty((K, C, n))

    def run(k: slice) -> None:  # LAPACK releases the GIL: networks in threads (vmc.core.threads)
        z[k] = np.linalg.eigh(gram[k] / scale[k])[1][..., :, 0]

    per_network(K, K >= 2, run)
    return z.reshape(K, C, 3, n // 3)


def predict(z: np.ndarray, phi: np.ndarray, dphi: np.ndarray | None = None):
    """Normalised images (K, ..., 4) the model expects for features phi (K, ..., F); with dphi
    (K, ..., L, F), also the Jacobian d image / dθ (K, ..., 4, L)."""
    extra = phi.ndim - 2
    zz = z.reshape(z.shape[:1] + (1,) * extra + z.shape[1:])  # (K, ..., 2, 3, F)
    lin = np.einsum("...crf,...f->...cr", zz, phi)  # (K, ..., 2, 3)
    den = lin[..., 2:3]
    image = (lin[..., :2] / den).reshape(phi.shape[:-1] + (4,))
    if dphi is None:
        return image
    dlin = np.einsum("...crf,...lf->...crl", zz, dphi)  # (K, ..., 2, 3, L)
    jac = (dlin[..., :2, :] - (lin[..., :2] / den)[..., None] * dlin[..., 2:3, :]) / den[..., None]
    return image, jac.reshape(phi.shape[:-1] + (4, dphi.shape[-2]))


def inverse(J: np.ndarray, metric: np.ndarray, floor: float = 1e-6) -> np.ndarray:
    """J⁺ (..., L, 4) of Jacobians J (..., 4, L) in the camera metric (metric (..., 4), broadcast):
    the least-squares inverse (Jᵀ M J)⁻¹ Jᵀ M for L ≤ 4, the minimum-norm one for L > 4. A small
    ridge (`floor` × the mean eigenvalue) keeps a near-singular J (the arm stretched out) finite.
    One batched small-matrix solve: much cheaper than numpy's SVD pseudo-inverse for 8 × 336 nodes."""
    root = np.sqrt(metric)[..., :, None]
    B = root * J  # M^(1/2) J
    L = J.shape[-1]
    if L <= 4:
        G = np.swapaxes(B, -1, -2) @ B  # (..., L, L)
        ridge = floor * np.trace(G, axis1=-2, axis2=-1)[..., None, None] / L
        return np.linalg.solve(G + ridge * np.eye(L), np.swapaxes(B, -1, -2)) * np.swapaxes(root, -1, -2)
    G = B @ np.swapaxes(B, -1, -2)  # (..., 4, 4)
    ridge = floor * np.trace(G, axis1=-2, axis2=-1)[..., None, None] / 4
    return np.swapaxes(B, -1, -2) @ np.linalg.solve(G + ridge * np.eye(4), np.eye(4)) * np.swapaxes(root, -1, -2)
