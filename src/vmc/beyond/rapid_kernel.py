"""The self-model's part of a rapid learning step, compiled with numba: the same arithmetic as
vmc.beyond.self_model (`SelfModel.model_after_step`), one network at a time.

vmc.model.kernel calls `model_step` for each network after the book's step 8 and the replayed
targets (`learn`, `learn_redundant` with their `rapid` argument): check the model's prediction of
the gross move, remember the step's two moves, decide whether the model is trusted, and move the
nodes that are due onto it. The fits themselves (Levenberg-Marquardt, vmc.beyond.chain) stay in
NumPy: the kernel stops before a step at which a network's fit is due, the glue fits, and the
kernel goes on. So NumPy and compiled learners fit the same models from the same moves.

It agrees with the NumPy code to rounding (tests/test_rapid_kernel.py): the matrix products and
the small solves here are plain loops where NumPy calls BLAS and LAPACK, and the node projection's
inverse is a Cholesky solve where NumPy pivots, so the last bits differ.

The model's state travels as one tuple (`state` below, built by `state_of`), its numbers as one
array (`PARAMETERS`), so that the kernel's loops take a single argument for rapid learning.
Importing this module imports numba; vmc.model.kernel imports it on a rapid learner's first step.
"""

from __future__ import annotations

import numba
import numpy as np

from ..core.trig import SINCOS_LIMIT, sincos_reduced
from .self_model import _CHECKED, _RING, first_fit_moves, lattice_neighbours

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")
# The per-node helpers are inlined where they are called: a call of a compiled function counts every
# array it is handed in and out (atomic operations), which cost more than these small loops.
_inline = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")

# The order of the numbers in `parameters` (see state_of).
PARAMETERS = ("trust", "noise_trust", "noise_fail", "step", "dirty", "drift", "block", "first_fit", "floor", "stuck")


def state_of(rapid, learner, networks: slice) -> tuple:
    """The self-model's arrays of `rapid` (vmc.beyond.rapid.RapidLearning) for some networks, as
    the compiled step takes them: views, changed in place; restarted (K,) gets the step of a
    restart in this call (-1 if none), for the glue to record."""
    c = rapid.config
    rapid.normalise_images(learner)
    k = networks
    N = learner.N
    parameters = np.array([c.model_trust, c.model_noise_trust, c.model_noise_fail, c.model_step, c.model_dirty,
                           c.model_drift, -(-N // c.model_sweep), first_fit_moves(learner.L), 1e-6, c.model_stuck])
    prismatic = np.asarray(learner.world.arm.prismatic, dtype=np.float64)
    return (rapid.misses[k], rapid.model_errors[k], rapid.checked[k], rapid.trusted[k], rapid.has_model[k],
            rapid.noise[k], rapid.moves_theta[k], rapid.moves_v[k], rapid.moves_count[k], rapid.next_fit[k],
            rapid.stale[k], rapid.dirty[k], rapid.drift[k], rapid.model_since[k], rapid.rot[k], rapid.shift[k],
            rapid.tip[k], rapid.cams[k], rapid.centre[k], rapid.scale[k], prismatic, parameters,
            lattice_neighbours(learner.coords) if learner.gas is None else np.zeros((0, 6), dtype=np.int64),
            np.empty((N, learner.L)), np.empty((N, 4 + 4 * learner.L)))


_sincos_fast = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")(sincos_reduced)


@_inline
def _sincos(x):
    """(sin x, cos x) by fdlibm's polynomials (vmc.core.trig), libm's far out."""
    if abs(x) < SINCOS_LIMIT or x != x:
        return _sincos_fast(x)
    return np.sin(x), np.cos(x)


@_inline
def _maximum(a, b):
    """np.maximum of two numbers: NaN if either is."""
    if a != a or b != b:
        return np.nan
    return a if a > b else b


@_jit
def _median(x, scratch):
    """The median of x's numbers (NaN left out; NaN if none), as vmc.beyond.self_model.nanmedian_rows."""
    n = 0
    for i in range(x.shape[0]):
        if x[i] == x[i]:
            scratch[n] = x[i]
            n += 1
    if n == 0:
        return np.nan
    s = scratch[:n]
    s.sort()  # in place: no array made
    low, high = s[max((n - 1) // 2, 0)], s[n // 2]
    return low if n % 2 == 1 else (low + high) / 2


@_inline
def _forward(rot, shift, tip, prismatic, theta, X, dX, origins, axes, R, Rn, p, q, derivatives):
    """X (3,) <- the chain's hand for commands theta (L,) (vmc.beyond.chain.forward); with
    derivatives, dX (3, L) <- dX/dθ. origins, axes (L, 3), R, Rn (3, 3), p, q (3,) are scratch."""
    L = theta.shape[0]
    for i in range(3):
        p[i] = 0.0
        for c in range(3):
            R[i, c] = 1.0 if i == c else 0.0
    for j in range(L):
        for i in range(3):
            q[i] = p[i] + (R[i, 0] * shift[j, 0] + R[i, 1] * shift[j, 1] + R[i, 2] * shift[j, 2])
        for i in range(3):
            for c in range(3):
                Rn[i, c] = R[i, 0] * rot[j, 0, c] + R[i, 1] * rot[j, 1, c] + R[i, 2] * rot[j, 2, c]
        for i in range(3):
            p[i] = q[i]
            origins[j, i] = q[i]
            axes[j, i] = Rn[i, 2]
            R[i, 2] = Rn[i, 2]
        x = theta[j]
        if prismatic[j] != 0.0:
            for i in range(3):
                p[i] = p[i] + axes[j, i] * x
                R[i, 0], R[i, 1] = Rn[i, 0], Rn[i, 1]
        else:
            s, c = _sincos(x)
            for i in range(3):
                R[i, 0], R[i, 1] = c * Rn[i, 0] + s * Rn[i, 1], c * Rn[i, 1] - s * Rn[i, 0]
    for i in range(3):
        X[i] = p[i] + (R[i, 0] * tip[0] + R[i, 1] * tip[1] + R[i, 2] * tip[2])
    if derivatives:
        for j in range(L):
            a0, a1, a2 = axes[j, 0], axes[j, 1], axes[j, 2]
            if prismatic[j] != 0.0:
                dX[0, j], dX[1, j], dX[2, j] = a0, a1, a2
            else:
                e0, e1, e2 = X[0] - origins[j, 0], X[1] - origins[j, 1], X[2] - origins[j, 2]
                dX[0, j], dX[1, j], dX[2, j] = a1 * e2 - a2 * e1, a2 * e0 - a0 * e2, a0 * e1 - a1 * e0


@_inline
def _project(cams, X, image, dimage, derivatives):
    """image (4,) <- both cameras' images of X (3,) (vmc.beyond.chain.project); with derivatives,
    dimage (4, 3) <- d image / dX."""
    for c in range(2):
        P = cams[c]
        n0 = P[0, 0] * X[0] + P[0, 1] * X[1] + P[0, 2] * X[2] + P[0, 3]
        n1 = P[1, 0] * X[0] + P[1, 1] * X[1] + P[1, 2] * X[2] + P[1, 3]
        depth = P[2, 0] * X[0] + P[2, 1] * X[1] + P[2, 2] * X[2] + P[2, 3]
        i0, i1 = n0 / depth, n1 / depth
        image[2 * c], image[2 * c + 1] = i0, i1
        if derivatives:
            for i in range(3):
                dimage[2 * c, i] = (P[0, i] - i0 * P[2, i]) / depth
                dimage[2 * c + 1, i] = (P[1, i] - i1 * P[2, i]) / depth


@_inline
def _solve_spd(G, B, out, Lc):
    """out (n, m) <- G⁻¹ B for a symmetric positive definite G (n, n), by Cholesky (Lc (n, n) scratch,
    its diagonal holding the reciprocals); False if G is not positive definite."""
    n = G.shape[0]
    for i in range(n):
        for j in range(i + 1):
            acc = G[i, j]
            for q in range(j):
                acc -= Lc[i, q] * Lc[j, q]
            if i == j:
                if not acc > 0:
                    return False
                Lc[i, i] = 1.0 / np.sqrt(acc)
            else:
                Lc[i, j] = acc * Lc[j, j]
    for col in range(B.shape[1]):
        for i in range(n):  # L y = b
            acc = B[i, col]
            for q in range(i):
                acc -= Lc[i, q] * out[q, col]
            out[i, col] = acc * Lc[i, i]
        for i in range(n - 1, -1, -1):  # Lᵀ x = y
            acc = out[i, col]
            for q in range(i + 1, n):
                acc -= Lc[q, i] * out[q, col]
            out[i, col] = acc * Lc[i, i]
    return True


@_jit
def _scratch(L):
    """The buffers of `_inverse` for L joints: root (4,), B (4, L), G, Lc (n, n), Bt (L, 4), Gi,
    eye (4, 4); n = min(L, 4)."""
    n = min(L, 4)
    return (np.empty(4), np.empty((4, L)), np.empty((n, n)), np.empty((n, n)), np.empty((L, 4)), np.empty((4, 4)),
            np.eye(4))


@_inline
def _inverse(J, metric, floor, Jp, scratch):
    """Jp (L, 4) <- J⁺ in the camera metric (vmc.beyond.self_model.inverse); False where it fails."""
    L = J.shape[1]
    root, B, G, Lc, Bt, Gi, eye = scratch
    for i in range(4):
        root[i] = np.sqrt(metric[i])
    for i in range(4):
        for j in range(L):
            B[i, j] = root[i] * J[i, j]
    if L <= 4:
        trace = 0.0
        for a in range(L):
            for b in range(L):
                acc = 0.0
                for i in range(4):
                    acc += B[i, a] * B[i, b]
                G[a, b] = acc
            trace += G[a, a]
        for a in range(L):
            G[a, a] += floor * trace / L
        for a in range(L):
            for i in range(4):
                Bt[a, i] = B[i, a]
        if not _solve_spd(G, Bt, Jp, Lc):
            return False
        for a in range(L):
            for i in range(4):
                Jp[a, i] *= root[i]
        return True
    trace = 0.0
    for a in range(4):
        for b in range(4):
            acc = 0.0
            for j in range(L):
                acc += B[a, j] * B[b, j]
            G[a, b] = acc
        trace += G[a, a]
    for a in range(4):
        G[a, a] += floor * trace / 4
    if not _solve_spd(G, eye, Gi, Lc):
        return False
    for j in range(L):
        for i in range(4):
            acc = 0.0
            for a in range(4):
                acc += B[a, j] * Gi[a, i]
            Jp[j, i] = acc * root[i]
    return True


@_inline
def _remember(k, theta, v, moves_theta, moves_v, moves_count, centre, scale):
    """One seen move into network k's ring of moves (images normalised)."""
    B = moves_theta.shape[1]
    slot = moves_count[k] % B
    for l in range(theta.shape[0]):
        moves_theta[k, slot, l] = theta[l]
    for i in range(4):
        moves_v[k, slot, i] = (v[i] - centre[k, i]) / scale[k, i]
    moves_count[k] += 1


@_inline
def _seen(theta, v):
    ok = True
    for i in range(v.shape[0]):
        ok = ok and np.isfinite(v[i])
    for l in range(theta.shape[0]):
        ok = ok and np.isfinite(theta[l])
    return ok


@_inline
def _miss(model, pose, w_r, m, X, dX, origins, axes, R, Rn, p3, q3, image, dimage):
    """|f(pose) - w_r| in the metric m, f the model = (rot, shift, tip, cams, centre, scale, prismatic)
    of one network (in image units)."""
    rot, shift, tip, cams, centre, scale, prismatic = model
    _forward(rot, shift, tip, prismatic, pose, X, dX, origins, axes, R, Rn, p3, q3, False)
    _project(cams, X, image, dimage, False)
    acc = 0.0
    for i in range(4):
        e = image[i] * scale[i] + centre[i] - w_r[i]
        acc += e * e * m[i]
    return np.sqrt(acc)


@_inline
def _image_jacobian(model, pose, out, X, dX, origins, axes, R, Rn, p3, q3, image, dimage):
    """out (4 + 4L,) <- the model's image f (image units) at pose (L,), then J = d v / dθ (4, L) flat."""
    rot, shift, tip, cams, centre, scale, prismatic = model
    L = pose.shape[0]
    _forward(rot, shift, tip, prismatic, pose, X, dX, origins, axes, R, Rn, p3, q3, True)
    _project(cams, X, image, dimage, True)
    for i in range(4):
        for l in range(L):
            out[4 + i * L + l] = (dimage[i, 0] * dX[0, l] + dimage[i, 1] * dX[1, l] + dimage[i, 2] * dX[2, l]) * scale[i]
        out[i] = image[i] * scale[i] + centre[i]


@_jit
def _borrow(k, due, limit, w, theta, A, m, model, neighbours, chosen, fj, take, candidate, X, dX, origins, axes,
            R, Rn, p3, q3, image, dimage):
    """`SelfModel._borrow` for network k's nodes due: a node the model sees more than `limit` from
    its w_r takes its best lattice neighbour's pose carried to w_r, θ_n + A_n (w_r - w_n), where the
    model sees that closer (every candidate from the poses as they were before this step's moves).
    fj (n, 4 + 4L) the model's images and Jacobians at the due nodes' poses, remade where one moved."""
    L = theta.shape[2]
    take[:] = False
    for q in range(due.shape[0]):
        r = due[q]
        own = 0.0
        for i in range(4):
            e = fj[q, i] - w[k, r, i]
            own += e * e * m[i]
        own = np.sqrt(own)
        if not own > limit:
            continue
        best = np.inf
        for j in range(neighbours.shape[1]):
            n = neighbours[r, j]
            if n < 0:
                continue
            finite = True
            for l in range(L):
                acc = 0.0
                for i in range(4):
                    acc += A[k, n, l, i] * (w[k, r, i] - w[k, n, i])
                candidate[l] = theta[k, n, l] + acc
                finite = finite and np.isfinite(candidate[l])
            if not finite:
                continue
            miss = _miss(model, candidate, w[k, r], m, X, dX, origins, axes, R, Rn, p3, q3, image, dimage)
            if miss < best:  # (the first of equal ones, as argmin; NaN never)
                best = miss
                chosen[q, :] = candidate
        take[q] = best < own
    for q in range(due.shape[0]):
        if take[q]:
            theta[k, due[q], :] = chosen[q]
            _image_jacobian(model, theta[k, due[q]], fj[q], X, dX, origins, axes, R, Rn, p3, q3, image, dimage)


@_jit
def make_work(N, L):
    """The buffers `model_step` works in (made once per call of the kernel's loops)."""
    return (np.empty(_RING), np.empty(3), np.empty((3, L)), np.empty(4), np.empty((4, 3)), np.empty((L, 3)),
            np.empty((L, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty(3), np.empty(3), np.empty((4, L)),
            np.empty((L, 4)), np.empty(L), np.empty((L, 4)), np.empty((4, 4)), _scratch(L),
            np.empty(N, dtype=np.int64), np.empty(N, dtype=np.bool_), np.empty(L))


@_jit
def model_step(k, t, active, th_i, v_i, th_f, v_f, moved, w_before, w, theta, A, metric, state, restarted, work):
    """Network k's self-model after step t's book update and replays (`SelfModel.model_after_step`
    without fast re-learning's alarms): moved (N,) the weights of step 8 on each node, w_before
    (N, 4) the nodes' w_r before the step; work: `make_work`'s buffers."""
    (misses, errors, checked, trusted, has_model, noise, moves_theta, moves_v, moves_count, next_fit,
     stale, dirty, drift, model_since, rot, shift, tip, cams, centre, scale, prismatic, parameters,
     neighbours, scratch_theta, scratch_fj) = state
    trust, noise_trust, noise_fail, max_step = parameters[0], parameters[1], parameters[2], parameters[3]
    dirty_limit, drift_limit, block = parameters[4], parameters[5], int(parameters[6])
    first_fit, floor, stuck = int(parameters[7]), parameters[8], parameters[9]
    (scratch, X, dX, image, dimage, origins, axes, R, Rn, p3, q3, Jn, Jp, d_theta, dA, rest, inverse_work,
     due, take, candidate) = work
    N, L = theta.shape[1], theta.shape[2]
    m = metric[k]
    typical = _median(misses[k], scratch)
    noise_norm = 0.0
    for i in range(4):
        noise_norm += m[i] * scale[k, i] * scale[k, i]
    noise_norm = noise[k] * np.sqrt(noise_norm)
    if has_model[k] and active:
        _forward(rot[k], shift[k], tip[k], prismatic, th_i, X, dX, origins, axes, R, Rn, p3, q3, False)
        _project(cams[k], X, image, dimage, False)
        now = 0.0
        for i in range(4):
            e = (image[i] - (v_i[i] - centre[k, i]) / scale[k, i]) * scale[k, i]
            now += e * e * m[i]
        now = np.sqrt(now)
        errors[k, t % _RING] = now
        if np.isfinite(now):
            checked[k] += 1
        # A trusted model that misses this move by more than it may: the arm or a camera changed.
        if trusted[k] and now > _maximum(trust * typical, noise_fail * noise_norm):
            moves_count[k], next_fit[k] = 0, first_fit
            errors[k, :] = np.nan
            checked[k], trusted[k], model_since[k], has_model[k] = 0, False, t, False
            restarted[k] = t
    if active:
        if _seen(th_i, v_i):
            _remember(k, th_i, v_i, moves_theta, moves_v, moves_count, centre, scale)
        if _seen(th_f, v_f):
            _remember(k, th_f, v_f, moves_theta, moves_v, moves_count, centre, scale)
    error = _median(errors[k], scratch)
    trusted[k] = (has_model[k] and active and checked[k] >= _CHECKED
                  and error < _maximum(trust * typical, noise_trust * noise_norm))
    for r in range(N):
        dirty[k, r] += moved[r]
        acc = 0.0
        for i in range(4):
            e = w[k, r, i] - w_before[r, i]
            acc += e * e * m[i]
        drift[k, r] += np.sqrt(acc)
    if not trusted[k]:
        return
    drift_limit *= typical
    # The nodes due: all after a refit, else those moved enough, and every node in turn.
    full = stale[k]
    stale[k] = False
    first = (t * block) % N
    n_due = 0
    for r in range(N):
        turn = (r - first + N) % N < block
        if full or dirty[k, r] >= dirty_limit or drift[k, r] >= drift_limit or turn:
            dirty[k, r], drift[k, r] = 0.0, 0.0
            due[n_due] = r
            n_due += 1
    model = (rot[k], shift[k], tip[k], cams[k], centre[k], scale[k], prismatic)
    for q_due in range(n_due):
        _image_jacobian(model, theta[k, due[q_due]], scratch_fj[q_due], X, dX, origins, axes, R, Rn, p3, q3,
                        image, dimage)
    if neighbours.shape[0] == N:
        _borrow(k, due[:n_due], stuck * typical, w, theta, A, m, model, neighbours, scratch_theta, scratch_fj,
                take[:n_due], candidate, X, dX, origins, axes, R, Rn, p3, q3, image, dimage)
    for q_due in range(n_due):
        r = due[q_due]
        for i in range(4):  # J = d v / dθ in image units, f the image
            for l in range(L):
                Jn[i, l] = scratch_fj[q_due, 4 + i * L + l]
            image[i] = scratch_fj[q_due, i]
        if not _inverse(Jn, m, floor, Jp, inverse_work):
            continue
        size = 0.0
        for l in range(L):
            acc = 0.0
            for i in range(4):
                acc += Jp[l, i] * (w[k, r, i] - image[i])
            d_theta[l] = acc
            size += acc * acc
        size = np.sqrt(size)
        shrink = min(1.0, max_step / max(size, 1e-300))
        ok = True
        for l in range(L):
            d_theta[l] *= shrink
            ok = ok and np.isfinite(d_theta[l])
        for i in range(4):  # I - J A
            for j in range(4):
                acc = 0.0
                for q in range(L):
                    acc += Jn[i, q] * A[k, r, q, j]
                rest[i, j] = (1.0 if i == j else 0.0) - acc
        for l in range(L):  # ΔA = J⁺ (I - J A)
            for j in range(4):
                acc = 0.0
                for i in range(4):
                    acc += Jp[l, i] * rest[i, j]
                dA[l, j] = acc
                ok = ok and np.isfinite(acc)
        if ok:
            for l in range(L):
                theta[k, r, l] += d_theta[l]
                for j in range(4):
                    A[k, r, l, j] += dA[l, j]
