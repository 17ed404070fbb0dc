"""The learning rule and the evaluation compiled with numba: the same arithmetic as the NumPy code.

`Learner._step` (vmc.model.learner) is the readable reference of the 8-step rule; this module is its
compiled twin for the common case, used by `Learner.step` when numba is installed (the `fast`
extra) and the configuration is one it covers (`vmc.model.learner.Learner.kernel_reason` says why not
otherwise): the lattice input map, ideal pinhole cameras, no fast re-learning, any serial arm, the
learned null space of a redundant arm included, and rapid learning's replays and self-model step
(vmc.beyond.rapid_kernel: the loops take a `rapid` argument and stop before a step at which a
network's self-model is to be fitted, which `learn_steps` does in NumPy before going on). It takes many steps per call, each network in turn
within a step (the networks are independent, so this is exactly lockstep), and agrees with the
NumPy step to rounding (tests/test_kernel.py): its sine and cosine are fdlibm's polynomials
(within an ulp of libm's), and it leaves out node updates whose weight is below 2^-53, which
would change a node by less than the rounding of its distance to the estimate. The evaluation
(`position_errors`) takes the targets 32 at a time, so that the winner search and the arm's
moves run over the block in the innermost loops (vector instructions).

What is learner and what is world stays apart as in vmc.model.learner: `_estimates` sees the world only
through `_move` (joint angles in, camera image out) and `_see` (a target's image); those two are
ground truth (forward kinematics from the arm's chain arrays, the cameras' projection), compiled
so that a step never leaves compiled code. `world_arrays` hands them the arrays of the world's
current arm and cameras.

Networks are independent, so `learn_steps` and `errors` split many networks among threads (the
compiled code releases the GIL): each thread takes some networks whole and writes only their rows,
so the results are bit for bit those of one thread (vmc.core.threads.per_network; VMC_THREADS=n sets
the number of threads, 1 for none, by default the cores this process may use).

Importing this module imports numba (about a second); vmc.model.learner imports it on the first step
only. Compiled code is cached on disk (cache=True): the first run on a machine compiles it once.
"""

from __future__ import annotations

import functools

import numba
import numpy as np

from ..core.threads import per_network as _per_network
from ..core.trig import SINCOS_LIMIT as _SINCOS_LIMIT, sincos_reduced as _sincos_reduced
from .guards import A_LIMIT as _A_LIMIT, THETA_LIMIT as _THETA_LIMIT  # the NumPy rule's bounds (globals: compiled in)
from .lattice import squared_lattice_distances
from ..beyond.rapid import REPLAY_CUT as _REPLAY_CUT
from ..beyond.rapid_kernel import make_work as _rapid_work, model_step as _model_step, state_of as _rapid_state

# error_model="numpy": IEEE division (inf, NaN) as in NumPy, no Python exception checks (smaller, faster code).
_jit = numba.njit(cache=True, nogil=True, error_model="numpy")


# --- the world (ground truth): forward kinematics and the cameras ---------------------------------


def world_arrays(world) -> tuple:
    """(origins (L, 4, 4), axes (L, 3), sliding (L,) 0/1, tip point (3,), cameras (4, 8)) of the
    world's current arm and cameras, for `_move` and `_see`."""
    arm, cams = world.arm, world.cameras
    key = getattr(world, "_kernel_key", None)
    if key is None or key[0] is not arm or key[1] is not cams:  # by identity: cheap
        arrays = (np.ascontiguousarray(arm.origins, dtype=float), np.ascontiguousarray(arm.axes, dtype=float),
                  np.asarray(arm.prismatic, dtype=float), np.ascontiguousarray(arm.tip[:3, 3], dtype=float),
                  np.ascontiguousarray(cams.homogeneous, dtype=float))
        world._kernel_key, world._kernel_arrays = (arm, cams), arrays
    return world._kernel_arrays


# sin and cos by fdlibm's polynomials (vmc.core.trig): within an ulp or two of libm for |x| below its
# limit, twice as fast, and free of branches, so that a loop over many joint angles compiles to
# vector instructions; libm beyond.
_sincos_inline = numba.njit(inline="always", cache=True, nogil=True, error_model="numpy")(_sincos_reduced)
_sincos_reduced = _jit(_sincos_reduced)


@_jit
def _sincos(x):
    """(sin x, cos x), libm's where |x| is beyond the reduction's range."""
    if abs(x) < _SINCOS_LIMIT or x != x:
        return _sincos_reduced(x)
    return np.sin(x), np.cos(x)


@_jit
def _end_effector(theta, origins, axes, sliding, tip, p):
    """p (3,) <- end-effector position for joint angles theta (L,): the chain applied to the tip."""
    p[0], p[1], p[2] = tip[0], tip[1], tip[2]
    for j in range(theta.shape[0] - 1, -1, -1):
        a0, a1, a2 = axes[j, 0], axes[j, 1], axes[j, 2]
        q0, q1, q2 = p[0], p[1], p[2]
        if sliding[j] != 0.0:
            q0, q1, q2 = q0 + theta[j] * a0, q1 + theta[j] * a1, q2 + theta[j] * a2
        else:  # Rodrigues: R q = (a·q) a + cos θ (q - (a·q) a) + sin θ (a × q)
            s, c = _sincos(theta[j])
            aq = a0 * q0 + a1 * q1 + a2 * q2
            r0 = aq * a0 + c * (q0 - aq * a0) + s * (a1 * q2 - a2 * q1)
            r1 = aq * a1 + c * (q1 - aq * a1) + s * (a2 * q0 - a0 * q2)
            r2 = aq * a2 + c * (q2 - aq * a2) + s * (a0 * q1 - a1 * q0)
            q0, q1, q2 = r0, r1, r2
        o = origins[j]
        p[0] = o[0, 0] * q0 + o[0, 1] * q1 + o[0, 2] * q2 + o[0, 3]
        p[1] = o[1, 0] * q0 + o[1, 1] * q1 + o[1, 2] * q2 + o[1, 3]
        p[2] = o[2, 0] * q0 + o[2, 1] * q1 + o[2, 2] * q2 + o[2, 3]


@_jit
def _end_effectors(theta, origins, axes, sliding, tip, p):
    """p (3, B) <- `_end_effector` of the B poses theta (L, B), the loops over poses innermost
    (vector instructions)."""
    L, B = theta.shape
    limited = True
    for l in range(L):
        for b in range(B):
            limited = limited and abs(theta[l, b]) < _SINCOS_LIMIT
    for b in range(B):
        p[0, b], p[1, b], p[2, b] = tip[0], tip[1], tip[2]
    for j in range(L - 1, -1, -1):
        a0, a1, a2 = axes[j, 0], axes[j, 1], axes[j, 2]
        o00, o01, o02, o03 = origins[j, 0, 0], origins[j, 0, 1], origins[j, 0, 2], origins[j, 0, 3]
        o10, o11, o12, o13 = origins[j, 1, 0], origins[j, 1, 1], origins[j, 1, 2], origins[j, 1, 3]
        o20, o21, o22, o23 = origins[j, 2, 0], origins[j, 2, 1], origins[j, 2, 2], origins[j, 2, 3]
        if sliding[j] != 0.0:
            for b in range(B):
                p[0, b] += theta[j, b] * a0
                p[1, b] += theta[j, b] * a1
                p[2, b] += theta[j, b] * a2
        else:
            for b in range(B):
                q0, q1, q2 = p[0, b], p[1, b], p[2, b]
                if limited:
                    s, c = _sincos_inline(theta[j, b])
                else:
                    s, c = _sincos(theta[j, b])
                aq = a0 * q0 + a1 * q1 + a2 * q2
                p[0, b] = aq * a0 + c * (q0 - aq * a0) + s * (a1 * q2 - a2 * q1)
                p[1, b] = aq * a1 + c * (q1 - aq * a1) + s * (a2 * q0 - a0 * q2)
                p[2, b] = aq * a2 + c * (q2 - aq * a2) + s * (a0 * q1 - a1 * q0)
        for b in range(B):
            q0, q1, q2 = p[0, b], p[1, b], p[2, b]
            p[0, b] = o00 * q0 + o01 * q1 + o02 * q2 + o03
            p[1, b] = o10 * q0 + o11 * q1 + o12 * q2 + o13
            p[2, b] = o20 * q0 + o21 * q1 + o22 * q2 + o23


@_jit
def _see_many(p, cams, v):
    """v (4, B) <- `_see` of the B points p (3, B)."""
    for j in range(4):
        for b in range(p.shape[1]):
            num = p[0, b] * cams[0, j] + p[1, b] * cams[1, j] + p[2, b] * cams[2, j] + cams[3, j]
            depth = p[0, b] * cams[0, j + 4] + p[1, b] * cams[1, j + 4] + p[2, b] * cams[2, j + 4] + cams[3, j + 4]
            v[j, b] = num / depth if depth > 0 else np.nan


@_jit
def _see(p, cams, u):
    """u (4,) <- both cameras' images of the point p (3,); NaN where a camera cannot see it."""
    for j in range(4):
        num = p[0] * cams[0, j] + p[1] * cams[1, j] + p[2] * cams[2, j] + cams[3, j]
        depth = p[0] * cams[0, j + 4] + p[1] * cams[1, j + 4] + p[2] * cams[2, j + 4] + cams[3, j + 4]
        u[j] = num / depth if depth > 0 else np.nan


@_jit
def _move(theta, origins, axes, sliding, tip, cams, p, v):
    """Command joint angles theta (L,); v (4,) <- where the cameras see the end effector."""
    _end_effector(theta, origins, axes, sliding, tip, p)
    _see(p, cams, v)


# --- the learner: one step of one network ------------------------------------------------------


@_jit
def _winner(w, metric, u):
    """argmin_r Σ_j M_j (u_j - w_rj)², the first minimum; as NumPy's argmin, the first NaN if any."""
    best, s = np.inf, 0
    for r in range(w.shape[0]):
        d = 0.0
        for j in range(4):
            e = u[j] - w[r, j]
            d += e * e * metric[j]
        if d != d:
            return r
        if d < best or r == 0:
            best, s = d, r
    return s


@_jit
def _secant(Bs, d_theta, dv, out):
    """out <- B* = B_s + (Δv - B_s Δθ) Δθᵀ / |Δθ|² (vmc.model.redundant.secant_update); B_s where unusable."""
    m, L = Bs.shape
    d2 = 0.0
    for l in range(L):
        d2 += d_theta[l] * d_theta[l]
    ok = np.isfinite(d2) and d2 > 0
    for i in range(m):
        ok = ok and np.isfinite(dv[i])
    if not ok:
        out[:, :] = Bs
        return
    scale = 1.0 / d2
    for i in range(m):
        r = dv[i]
        for l in range(L):
            r -= Bs[i, l] * d_theta[l]
        r *= scale
        for l in range(L):
            out[i, l] = Bs[i, l] + r * d_theta[l]


@_jit
def _null_projector(B, row_weights, task_dim, P):
    """P (L, L) <- projector onto the L - task_dim joint directions B (m, L) moves least, its rows
    weighted by row_weights (m,) (vmc.model.redundant.null_space_projector).

    Those directions are B's right-singular vectors past the first task_dim: the eigenvectors of
    the L - task_dim smallest eigenvalues of (WB)ᵀ(WB), found here by cyclic Jacobi rotations
    (a few sweeps for L = 5; LAPACK's SVD costs more in call overhead than the whole step).
    Equal eigenvalues (a B of lower rank) keep the lower joint indices in front, as LAPACK does
    for B = 0.
    """
    m, L = B.shape
    G = np.zeros((L, L))
    V = np.zeros((L, L))
    for a in range(L):
        V[a, a] = 1.0
        for b in range(L):
            acc = 0.0
            for i in range(m):
                wi = row_weights[i] * row_weights[i]
                acc += wi * B[i, a] * B[i, b]
            G[a, b] = acc
    for _ in range(12):  # quadratic convergence: 3 or 4 sweeps
        off, total = 0.0, 0.0
        for a in range(L):
            for b in range(L):
                total += G[a, b] * G[a, b]
                if a != b:
                    off += G[a, b] * G[a, b]
        # Off-diagonal part at 1e-14 of the whole: the null directions to ~1e-13 (rounding of
        # the largest entries keeps it from reaching 0, so an exact test would spin the sweeps out).
        if off <= 1e-28 * total:
            break
        for p in range(L - 1):
            for q in range(p + 1, L):
                if G[p, q] == 0.0:
                    continue
                zeta = (G[q, q] - G[p, p]) / (2.0 * G[p, q])
                t = 1.0 / (abs(zeta) + np.sqrt(zeta * zeta + 1.0))
                if zeta < 0:
                    t = -t
                c = 1.0 / np.sqrt(t * t + 1.0)
                s = t * c
                for r in range(L):  # G <- G J (columns p, q), V <- V J
                    gp, gq = G[r, p], G[r, q]
                    G[r, p], G[r, q] = c * gp - s * gq, s * gp + c * gq
                    vp, vq = V[r, p], V[r, q]
                    V[r, p], V[r, q] = c * vp - s * vq, s * vp + c * vq
                for r in range(L):  # G <- Jᵀ G (rows p, q)
                    gp, gq = G[p, r], G[q, r]
                    G[p, r], G[q, r] = c * gp - s * gq, s * gp + c * gq
                G[p, q] = G[q, p] = 0.0
    # The task_dim largest eigenvalues (ties: lower index first) span B's row space; the rest its null space.
    top = np.zeros(L, dtype=np.bool_)
    for _ in range(task_dim):
        best = -1
        for a in range(L):
            if not top[a] and (best < 0 or G[a, a] > G[best, best]):
                best = a
        top[best] = True
    for a in range(L):
        for b in range(L):
            acc = 0.0
            for j in range(L):
                if not top[j]:
                    acc += V[a, j] * V[b, j]
            P[a, b] = acc


@_jit
def _estimates(k, w, theta, A, metric, x, t, min_dv2, limit, guard, unseen, diverged_at,
               origins, axes, sliding, tip, cams, u, th_i, th_f, v_i, v_f, t_star, A_star, p, last, last_s):
    """Steps 1-7 for network k: returns (s, gross move seen & active, a_ok & active, active).

    Fills u (4,), th_i, th_f (L,), v_i, v_f (4,), θ* (L,), A* (L, 4); p (3,) is scratch. The
    movement goes to last_s[k] (the winner) and last[k] = (u, v_i, v_f, θ_i, θ_f).
    """
    L = theta.shape[2]
    m = metric[k]
    # 2. The cameras see the target. 3. The winner.
    _see(x, cams, u)
    s = _winner(w[k], m, u)
    w_s, theta_s, A_s = w[k, s], theta[k, s], A[k, s]
    # 4. Gross move θ_i = θ_s + A_s (u - w_s).
    for l in range(L):
        acc = 0.0
        for j in range(4):
            acc += A_s[l, j] * (u[j] - w_s[j])
        th_i[l] = theta_s[l] + acc
    _move(th_i, origins, axes, sliding, tip, cams, p, v_i)
    # 5. Corrective move θ_f = θ_i + A_s (u - v_i); d_theta kept in t_star for now.
    norm2 = 0.0
    for l in range(L):
        acc = 0.0
        for j in range(4):
            acc += A_s[l, j] * (u[j] - v_i[j])
        t_star[l] = acc
        th_f[l] = th_i[l] + acc
        norm2 += acc * acc
    _move(th_f, origins, axes, sliding, tip, cams, p, v_f)
    # 7. θ* = θ_s + (A_s (u - v_i) within the trust region),  A* = A_s + A_s (u - v_f) (M Δv)ᵀ / Δvᵀ M Δv.
    scale = 1.0
    if limit >= 0 and not norm2 <= limit * limit:
        root = np.sqrt(norm2)
        scale = min(1.0, limit / max(root, 1e-300)) if norm2 == norm2 else np.nan
    dv2 = 0.0
    for j in range(4):
        dv = v_f[j] - v_i[j]
        dv2 += m[j] * dv * dv
    a_ok = dv2 >= min_dv2 and dv2 > 0  # False where unseen (NaN)
    seen = np.isfinite(dv2)  # both moves seen: Δv is known
    gross = np.isfinite(v_i[0]) and np.isfinite(v_i[1]) and np.isfinite(v_i[2]) and np.isfinite(v_i[3])  # θ* is known
    bad = False
    for l in range(L):
        t_star[l] = theta_s[l] + t_star[l] * scale
        if gross and not abs(t_star[l]) < _THETA_LIMIT:
            bad = True
        if not np.isfinite(theta_s[l]):
            bad = True
        res = 0.0
        for j in range(4):
            res += A_s[l, j] * (u[j] - v_f[j])
        for j in range(4):
            if a_ok:
                A_star[l, j] = A_s[l, j] + res / dv2 * ((v_f[j] - v_i[j]) * m[j])
                if not abs(A_star[l, j]) < _A_LIMIT:
                    bad = True
            else:
                A_star[l, j] = A_s[l, j]
            if not np.isfinite(A_s[l, j]):
                bad = True
    # A diverged network stops learning: its state stays as it was before this step.
    if bad and diverged_at[k] < 0:
        diverged_at[k] = t
    active = diverged_at[k] < 0
    if seen and not a_ok and active:
        guard[k] += 1
    if not seen and active:
        unseen[k] += 1
    if not (gross and active):
        t_star[:] = theta_s
    if not (a_ok and active):
        A_star[:, :] = A_s
    last_s[k] = s
    for j in range(4):
        last[k, j], last[k, 4 + j], last[k, 8 + j] = u[j], v_i[j], v_f[j]
    for l in range(L):
        last[k, 12 + l], last[k, 12 + L + l] = th_i[l], th_f[l]
    return s, gross and active, a_ok and active, active


# Weights ε h below this are left out of steps 6 and 8: such a node would move by less than the
# rounding error of its own distance to the estimate (x* - x_r), and skipping it spares most of
# a late step's work (and the slow arithmetic of subnormal numbers, which h reaches far away).
_NEGLIGIBLE = 2.0 ** -53


@_jit
def _neighbourhood_row(schedules, t, row):
    """row (2, D) <- ε h and ε' h' of step t at squared lattice distance d = 0 .. D - 1, as
    `Learner._neighbourhoods` computes them: exp(d · (-1 / 2σ²)) · ε, or (d = 0) · ε where σ = 0;
    0 where below _NEGLIGIBLE. The schedules x(t) = x_i (x_f / x_i)^(min(t, t_max) / t_max) of
    vmc.core.schedules.Schedule, or with rapid learning's head start (vmc.beyond.rapid.KneeSchedule)
    the progress max(t / t_max, p_k min(t / t_k, 1)) (held at 1) in place of min(t, t_max) / t_max
    (schedules (4, 5): initial, final, t_max, t_k, p_k of ε, ε', σ, σ'; p_k = 0 for a Schedule)."""
    size = row.shape[1]
    value = np.empty(4)
    for q in range(4):
        initial, final, t_max = schedules[q, 0], schedules[q, 1], schedules[q, 2]
        knee_t, knee_progress = schedules[q, 3], schedules[q, 4]
        if knee_progress == 0:
            progress = min(t, t_max) / t_max
        else:
            progress = min(max(t / t_max, knee_progress * min(t / knee_t, 1.0)), 1.0)
        value[q] = 0.0 if initial == 0 else initial * (final / initial) ** progress
    for which in range(2):
        eps, sigma = value[which], value[which + 2]
        if sigma > 0:
            # exp(d · rate) exactly every 8th d, times exp(rate) in between (8 roundings at most).
            rate = -0.5 / (sigma * sigma)
            q = np.exp(rate)
            h = 1.0
            for d in range(size):
                h = np.exp(d * rate) if d % 8 == 0 else h * q
                row[which, d] = h * eps if h * eps >= _NEGLIGIBLE else 0.0
        else:
            for d in range(size):
                row[which, d] = eps if d == 0 else 0.0


@_jit
def _update(k, s, w, theta, A, table_i, d2i, u, t_star, A_star, learn_w, learn_theta, learn_A):
    """Steps 6 and 8: w_r += ε h_rs (u - w_r), θ_r += ε' h'_rs (θ* - θ_r), A_r += ε' h'_rs (A* - A_r).

    A node whose weight is 0 (negligible far from the winner late in learning, or the guard
    masked the update) would not change: it is skipped.
    """
    N, L = theta.shape[1], theta.shape[2]
    wk, tk, Ak = w[k], theta[k], A[k]
    u0, u1, u2, u3 = u[0], u[1], u[2], u[3]
    ds = d2i[s]
    for r in range(N):
        idx = ds[r]
        h = table_i[0, idx] if learn_w else 0.0
        h_out = table_i[1, idx]
        if h != 0.0:
            wr = wk[r]
            wr[0] += h * (u0 - wr[0])
            wr[1] += h * (u1 - wr[1])
            wr[2] += h * (u2 - wr[2])
            wr[3] += h * (u3 - wr[3])
        if h_out != 0.0:
            if learn_theta:
                tr = tk[r]
                for l in range(L):
                    tr[l] += h_out * (t_star[l] - tr[l])
            if learn_A:
                for l in range(L):
                    a, b = Ak[r, l], A_star[l]
                    a[0] += h_out * (b[0] - a[0])
                    a[1] += h_out * (b[1] - a[1])
                    a[2] += h_out * (b[2] - a[2])
                    a[3] += h_out * (b[3] - a[3])


@_jit
def _step_scratch(L, d2_size):
    """The buffers one learning step works in, made once per call of `learn`/`learn_redundant`:
    the neighbourhood row (2, d2_size); u, θ_i, θ_f, v_i, v_f, θ*, p; A* (L, 4)."""
    return (np.empty((2, d2_size)), np.empty(4), np.empty(L), np.empty(L), np.empty(4), np.empty(4),
            np.empty(L), np.empty(3), np.empty((L, 4)))


# --- rapid learning (vmc.beyond.rapid): the replayed targets and the self-model's step ---------------


@numba.njit(inline="always", cache=True, nogil=True, error_model="numpy")  # (16 calls a step: no call overhead)
def _nearest(wT, metric, u, d):
    """`_winner` in two passes over the nodes' coordinates wT (4, N) (a transposed copy: the first
    pass runs in vector instructions): the distances d (N,), then their first minimum (the first
    NaN if any)."""
    N = wT.shape[1]
    m0, m1, m2, m3 = metric[0], metric[1], metric[2], metric[3]
    u0, u1, u2, u3 = u[0], u[1], u[2], u[3]
    w0, w1, w2, w3 = wT[0], wT[1], wT[2], wT[3]
    for r in range(N):
        e0, e1, e2, e3 = u0 - w0[r], u1 - w1[r], u2 - w2[r], u3 - w3[r]
        d[r] = e0 * e0 * m0 + e1 * e1 * m1 + e2 * e2 * m2 + e3 * e3 * m3
    best, s = np.inf, 0
    for r in range(N):
        x = d[r]
        if x != x:
            return r
        if x < best or r == 0:
            best, s = x, r
    return s


@_jit
def _replay(k, t, u, w, metric, table, order, order_d2, active, targets, draws, d, wT):
    """vmc.beyond.rapid.RapidLearning._replay for network k: this step's target into the ring
    targets (K, B, 4), then step 6 again for up to len(draws) remembered targets, draws (R,) the
    network's uniform numbers for this step. order, order_d2: `_lattice_order`; d (N,), wT (4, N)
    scratch."""
    B = targets.shape[1]
    for j in range(4):
        targets[k, t % B, j] = u[j]
    count = min(t + 1, B)
    kept = 0
    for b in range(B):
        if np.isfinite(targets[k, b, 0]):
            kept += 1
    R = draws.shape[0]
    replays = min(R, kept // 4)  # never more than a quarter of the targets kept
    cut = _REPLAY_CUT * table[0, 0]  # (table[0, 0]: the winner's weight ε)
    wk = w[k]
    if replays > 0:
        for r in range(wk.shape[0]):
            for j in range(4):
                wT[j, r] = wk[r, j]
    for i in range(replays):
        ur = targets[k, int(draws[i] * count)]
        if not (active and np.isfinite(ur[0]) and np.isfinite(ur[1]) and np.isfinite(ur[2]) and np.isfinite(ur[3])):
            continue
        winner = _nearest(wT, metric[k], ur, d)
        near, near_d2 = order[winner], order_d2[winner]
        for q in range(near.shape[0]):  # outwards from the winner, until the weights are negligible
            h = table[0, near_d2[q]]
            if not h >= cut:
                break
            r = near[q]
            wr = wk[r]
            for j in range(4):
                wr[j] += h * (ur[j] - wr[j])
                wT[j, r] = wr[j]


@_jit
def _rapid_due(rapid, diverged_at):
    """Whether a network's self-model is to be fitted before this step (the glue fits in NumPy)."""
    state = rapid[2]
    moves_count, next_fit = state[8], state[9]
    for k in range(moves_count.shape[0]):
        if diverged_at[k] < 0 and moves_count[k] >= next_fit[k]:
            return True
    return False


@_jit
def _rapid_after(rapid, i, k, t, s, table, d2i, active, learn_theta, w, theta, A, metric, u, th_i, v_i, th_f, v_f,
                 moved, w_before, wT, work):
    """Rapid learning after network k's step 8 (vmc.beyond.rapid.RapidLearning.after_step): the gross
    miss, the replays, the self-model. rapid = (targets, draws (n, K, R), the self-model's state
    (vmc.beyond.rapid_kernel.state_of), restarted (K,), and `_lattice_order`'s two arrays)."""
    targets, draws, state, restarted, order, order_d2 = rapid
    acc = 0.0
    for j in range(4):
        e = u[j] - v_i[j]
        acc += e * e * metric[k, j]
    state[0][k, t % state[0].shape[1]] = np.sqrt(acc)  # the misses' ring
    if draws.shape[2] > 0:  # (moved: scratch here)
        _replay(k, t, u, w, metric, table, order, order_d2, active, targets, draws[i, k], moved, wT)
    ds = d2i[s]
    for r in range(w.shape[1]):  # the weights of step 8 on each node
        moved[r] = table[1, ds[r]] if learn_theta else 0.0
    _model_step(k, t, active, th_i, v_i, th_f, v_f, moved, w_before, w, theta, A, metric, state, restarted, work)


@_jit
def learn(w, theta, A, metric, targets, schedules, d2i, d2_size, t0, min_dv2, limit, guard, unseen, diverged_at,
          origins, axes, sliding, tip, cams, last, last_s, rapid=None):
    """n learning steps of K networks with targets (n, K, 3), changing the state arrays in place.

    schedules (4, 5): see `_neighbourhood_row`; d2i (N, N) the squared lattice distances as
    integers, all below d2_size. last (K, 12 + 2L) and last_s (K,) get the last step's movement
    (`_estimates`). Step by step, each network in turn (they are independent: exactly lockstep).
    rapid: rapid learning's arrays (`_rapid_after`), or None. Returns the steps taken: n, or with
    rapid learning fewer where a network's self-model is to be fitted before the next.
    """
    n, K = targets.shape[0], targets.shape[1]
    N, L = theta.shape[1], theta.shape[2]
    table, u, th_i, th_f, v_i, v_f, t_star, p, A_star = _step_scratch(L, d2_size)
    moved, w_before, wT = np.empty(N), np.empty((N, 4)), np.empty((4, N))
    if rapid is not None:
        work = _rapid_work(N, L)
    for i in range(n):
        if rapid is not None and i > 0 and _rapid_due(rapid, diverged_at):
            return i
        _neighbourhood_row(schedules, float(t0 + i), table)
        for k in range(K):
            if rapid is not None:
                w_before[:, :] = w[k]
            s, learn_theta, learn_A, active = _estimates(
                k, w, theta, A, metric, targets[i, k], t0 + i, min_dv2, limit, guard, unseen,
                diverged_at, origins, axes, sliding, tip, cams, u, th_i, th_f, v_i, v_f, t_star, A_star, p, last, last_s)
            _update(k, s, w, theta, A, table, d2i, u, t_star, A_star, active, learn_theta, learn_A)
            if rapid is not None:
                _rapid_after(rapid, i, k, t0 + i, s, table, d2i, active, learn_theta, w, theta, A, metric, u,
                             th_i, v_i, th_f, v_f, moved, w_before, wT, work)
    return n


@_jit
def learn_redundant(w, theta, A, metric, targets, schedules, d2i, d2_size, t0, min_dv2, limit, guard, unseen,
                    diverged_at, origins, axes, sliding, tip, cams, last, last_s,
                    B, row_weights, theta0, task_dim, null_gain, midrange_gain, explore, normals, last_P, rapid=None):
    """`learn` for a redundant arm with the learned null space (vmc.model.redundant.NullSpaceResolver):
    B (K, N, 4, L) the learned forward Jacobians; normals (n, K, L) the exploration's draws;
    last_P (K, L, L) gets the last step's null-space projectors. Returns the steps taken (as `learn`)."""
    n, K = targets.shape[0], targets.shape[1]
    N, L = theta.shape[1], theta.shape[2]
    table, u, th_i, th_f, v_i, v_f, t_star, p, A_star = _step_scratch(L, d2_size)
    B_star, B_tmp, P, PA = np.empty((4, L)), np.empty((4, L)), np.empty((L, L)), np.empty((L, 4))
    d_theta, dv, g, th_e, v_e = np.empty(L), np.empty(4), np.empty(L), np.empty(L), np.empty(4)
    moved, w_before, wT = np.empty(N), np.empty((N, 4)), np.empty((4, N))
    if rapid is not None:
        work = _rapid_work(N, L)
    for i in range(n):
        if rapid is not None and i > 0 and _rapid_due(rapid, diverged_at):
            return i
        _neighbourhood_row(schedules, float(t0 + i), table)
        for k in range(K):
            if rapid is not None:
                w_before[:, :] = w[k]
            s, learn_theta, learn_A, active = _estimates(
                k, w, theta, A, metric, targets[i, k], t0 + i, min_dv2, limit, guard, unseen,
                diverged_at, origins, axes, sliding, tip, cams, u, th_i, th_f, v_i, v_f, t_star, A_star, p, last, last_s)
            # Null-space corrections of θ* and A* (vmc.model.redundant.NullSpaceResolver.adjust).
            for l in range(L):
                d_theta[l] = th_f[l] - th_i[l]
            for j in range(4):
                dv[j] = v_f[j] - v_i[j]
            _secant(B[k, s], d_theta, dv, B_star)
            _null_projector(B_star, row_weights[k], task_dim, P)
            if explore != 0.0:
                norm = 0.0
                for l in range(L):
                    acc = 0.0
                    for q in range(L):
                        acc += P[l, q] * normals[i, k, q]
                    g[l] = acc
                    norm += acc * acc
                factor = explore / max(np.sqrt(norm), 1e-300)
                for l in range(L):
                    g[l] *= factor
                    th_e[l] = (th_f[l] if np.isfinite(th_f[l]) else 0.0) + g[l]
                _move(th_e, origins, axes, sliding, tip, cams, p, v_e)
                for j in range(4):
                    dv[j] = v_e[j] - v_f[j]
                B_tmp[:, :] = B_star
                _secant(B_tmp, g, dv, B_star)
            if null_gain != 0.0:  # A* -= μ P A*
                PA[:, :] = 0.0
                for l in range(L):
                    for q in range(L):
                        for j in range(4):
                            PA[l, j] += P[l, q] * A_star[q, j]
                for l in range(L):
                    for j in range(4):
                        A_star[l, j] -= null_gain * PA[l, j]
            if midrange_gain != 0.0:  # θ* -= β P (θ* - θ⁰)
                for l in range(L):
                    acc = 0.0
                    for q in range(L):
                        acc += P[l, q] * (t_star[q] - theta0[q])
                    g[l] = acc
                for l in range(L):
                    t_star[l] -= midrange_gain * g[l]
            last_P[k] = P
            _update(k, s, w, theta, A, table, d2i, u, t_star, A_star, active, learn_theta, learn_A)
            # Step 8 for B, with the A update's weights (a zero weight changes nothing: skipped).
            if learn_A:
                Bk, ds, Bs = B[k].reshape(N, 4 * L), d2i[s], B_star.reshape(4 * L)  # one loop over a node's 4L entries
                for r in range(N):
                    h_A = table[1, ds[r]]
                    if h_A != 0.0:
                        Br = Bk[r]
                        for q in range(4 * L):
                            Br[q] += h_A * (Bs[q] - Br[q])
            if rapid is not None:
                _rapid_after(rapid, i, k, t0 + i, s, table, d2i, active, learn_theta, w, theta, A, metric, u,
                             th_i, v_i, th_f, v_f, moved, w_before, wT, work)
    return n


# --- using the learned maps (evaluation) ----------------------------------------------------------


@_jit
def _scored_winner(wm, norms, u):
    """argmin_r |w_r|²_M - 2 u·(M w_r) for one target u (4,), as NumPy's argmin (first NaN if any)."""
    a0, a1, a2, a3 = 2.0 * u[0], 2.0 * u[1], 2.0 * u[2], 2.0 * u[3]
    s, best = 0, np.inf
    for r in range(norms.shape[0]):
        x = norms[r] - (a0 * wm[0, r] + a1 * wm[1, r] + a2 * wm[2, r] + a3 * wm[3, r])
        if x != x:
            return r
        if x < best or r == 0:
            s, best = r, x
    return s


_BLOCK = 32  # targets per pass over the nodes in `_winners`: their running minima fit in registers


@_jit
def _winners(wm, norms, finite_w, u, out):
    """out (M,) <- the winners of targets u (M, 4), _BLOCK targets per pass over the nodes.

    wm (4, N) the metric-weighted nodes, norms (N,) their weighted squared lengths; finite_w
    whether all are finite (else, and for blocks with a NaN target, the careful one-target loop).
    The inner loop runs over the block's targets, so that it compiles to vector instructions.
    """
    M, N = u.shape[0], norms.shape[0]
    a0, a1, a2, a3 = np.empty(_BLOCK), np.empty(_BLOCK), np.empty(_BLOCK), np.empty(_BLOCK)
    best, s = np.empty(_BLOCK), np.empty(_BLOCK, dtype=np.int64)
    for i0 in range(0, M, _BLOCK):
        nb = min(_BLOCK, M - i0)
        ok = finite_w
        for b in range(nb):
            for j in range(4):
                ok = ok and np.isfinite(u[i0 + b, j])
        if not ok:
            for b in range(i0, i0 + nb):
                out[b] = _scored_winner(wm, norms, u[b])
            continue
        for b in range(_BLOCK):
            i = i0 + b if b < nb else i0  # a short last block repeats its first target
            a0[b], a1[b], a2[b], a3[b] = 2.0 * u[i, 0], 2.0 * u[i, 1], 2.0 * u[i, 2], 2.0 * u[i, 3]
            best[b], s[b] = np.inf, 0
        for r in range(N):
            w0, w1, w2, w3, nr = wm[0, r], wm[1, r], wm[2, r], wm[3, r], norms[r]
            for b in range(_BLOCK):
                x = nr - (a0[b] * w0 + a1[b] * w1 + a2[b] * w2 + a3[b] * w3)
                lower = x < best[b]  # strict: the first minimum, as argmin
                best[b] = x if lower else best[b]
                s[b] = r if lower else s[b]
        for b in range(nb):
            out[i0 + b] = s[b]


@_jit
def _weighted_nodes(w, metric, wm, norms):
    """wm (4, N) <- M w_r, norms (N,) <- |w_r|²_M for one network's nodes w (N, 4); returns whether all are finite."""
    finite = True
    for r in range(w.shape[0]):
        acc = 0.0
        for j in range(4):
            wm[j, r] = w[r, j] * metric[j]
            acc += wm[j, r] * w[r, j]
        norms[r] = acc
        finite = finite and np.isfinite(acc)
    return finite


@_jit
def _moves(w, theta, A, u, winner, i0, nb, origins, axes, sliding, tip, cams, th, p, v):
    """The gross move θ = θ_s + A_s (u - w_s) and the corrective moves θ += A_s (u - v) of one
    network (w (N, 4), theta (N, L), A (N, L, 4)) for its targets i0 .. i0 + nb - 1 seen at u
    (M, 4) with winners (M,), all of a block at once: th (C + 1, L, B) the joint angles, p
    (C + 1, 3, B) where the end effector went [ground truth], v (C + 1, 4, B) where the cameras
    saw it. B = _BLOCK; a short block repeats its first target. The winners' maps are gathered
    first, so that every move runs over the block in the innermost loop."""
    C, L = th.shape[0] - 1, th.shape[1]
    A_s, seen_u, d = np.empty((L, 4, _BLOCK)), np.empty((4, _BLOCK)), np.empty((4, _BLOCK))
    correct = np.ones(_BLOCK, dtype=np.bool_)
    for b in range(_BLOCK):
        i = i0 + b if b < nb else i0
        r = winner[i]
        for j in range(4):
            seen_u[j, b] = u[i, j]
            d[j, b] = u[i, j] - w[r, j]
        for l in range(L):
            th[0, l, b] = theta[r, l]
            for j in range(4):
                A_s[l, j, b] = A[r, l, j]
    for c in range(C + 1):
        if c > 0:
            for b in range(_BLOCK):  # where the cameras did not see the end effector, nothing to correct by
                correct[b] = (np.isfinite(v[c - 1, 0, b]) and np.isfinite(v[c - 1, 1, b])
                              and np.isfinite(v[c - 1, 2, b]) and np.isfinite(v[c - 1, 3, b]))
                for j in range(4):
                    d[j, b] = seen_u[j, b] - v[c - 1, j, b]
        for l in range(L):
            for b in range(_BLOCK):
                acc = 0.0
                for j in range(4):
                    acc += A_s[l, j, b] * d[j, b]
                th[c, l, b] = (th[0, l, b] if c == 0 else th[c - 1, l, b]) + (acc if correct[b] else 0.0)
        _end_effectors(th[c], origins, axes, sliding, tip, p[c])
        _see_many(p[c], cams, v[c])


@_jit
def reach_many(w, theta, A, metric, u, corrections, origins, axes, sliding, tip, cams,
               winner, thetas, seen, ends):
    """`vmc.model.learner.position` for K networks and M targets seen at u (K, M, 4), compiled.

    Fills winner (K, M), thetas (C + 1, K, M, L), seen (C + 1, K, M, 4) and the true end-effector
    positions ends (C + 1, K, M, 3) [ground truth, for the evaluation]. The winner is found as in
    `vmc.model.learner.winners`: argmin_r |w_r|²_M - 2 u·(M w_r).
    """
    K, M = u.shape[0], u.shape[1]
    N, L = w.shape[1], theta.shape[2]
    wm, norms = np.empty((4, N)), np.empty(N)
    th, p, v = np.empty((corrections + 1, L, _BLOCK)), np.empty((corrections + 1, 3, _BLOCK)), \
        np.empty((corrections + 1, 4, _BLOCK))
    for k in range(K):
        _winners(wm, norms, _weighted_nodes(w[k], metric[k], wm, norms), u[k], winner[k])
        for i0 in range(0, M, _BLOCK):
            nb = min(_BLOCK, M - i0)
            _moves(w[k], theta[k], A[k], u[k], winner[k], i0, nb, origins, axes, sliding, tip, cams, th, p, v)
            for c in range(corrections + 1):
                for b in range(nb):
                    thetas[c, k, i0 + b] = th[c, :, b]
                    seen[c, k, i0 + b] = v[c, :, b]
                    ends[c, k, i0 + b] = p[c, :, b]


@_jit
def position_errors(w, theta, A, metric, targets, corrections, origins, axes, sliding, tip, cams, errors):
    """errors (K, C + 1) <- mean distance end effector - target over the targets (K, M, 3) after
    the gross move and after each correction (vmc.model.evaluation.positioning_error), compiled.

    The learner's side sees the targets only through `_see` and the arm only through `_move`;
    the distances are ground truth, for the evaluation.
    """
    K, M = targets.shape[0], targets.shape[1]
    N, L = w.shape[1], theta.shape[2]
    wm, norms = np.empty((4, N)), np.empty(N)
    u, winner = np.empty((M, 4)), np.empty(M, dtype=np.int64)
    th, p, v = np.empty((corrections + 1, L, _BLOCK)), np.empty((corrections + 1, 3, _BLOCK)), \
        np.empty((corrections + 1, 4, _BLOCK))
    for k in range(K):
        for i in range(M):
            _see(targets[k, i], cams, u[i])
        _winners(wm, norms, _weighted_nodes(w[k], metric[k], wm, norms), u, winner)
        errors[k, :] = 0.0
        for i0 in range(0, M, _BLOCK):
            nb = min(_BLOCK, M - i0)
            _moves(w[k], theta[k], A[k], u, winner, i0, nb, origins, axes, sliding, tip, cams, th, p, v)
            for c in range(corrections + 1):
                for b in range(nb):
                    x = targets[k, i0 + b]
                    errors[k, c] += np.sqrt((p[c, 0, b] - x[0]) ** 2 + (p[c, 1, b] - x[1]) ** 2
                                            + (p[c, 2, b] - x[2]) ** 2)
        for c in range(corrections + 1):
            errors[k, c] /= M


# --- the glue: what vmc.model.learner calls ---------------------------------------------------------------

# Less work than this (network-steps, or network-targets for the evaluation) stays in one thread:
# handing a part to another thread costs some tens of microseconds.
_PARALLEL_STEPS = 64
_PARALLEL_TARGETS = 2000


@functools.lru_cache(maxsize=8)
def _lattice_index(shape: tuple) -> np.ndarray:
    """Squared lattice distances (N, N) as integers (indices into the per-step neighbourhood table),
    and one more than the largest."""
    d2 = squared_lattice_distances(shape)
    index = np.rint(d2).astype(np.int64)
    if not np.array_equal(index, d2):
        raise ValueError("squared lattice distances must be whole numbers")
    return index, int(index.max()) + 1


@functools.lru_cache(maxsize=8)
def _lattice_order(shape: tuple) -> tuple[np.ndarray, np.ndarray]:
    """Per node, every node in order of lattice distance from it (N, N), and those squared distances
    (N, N) as table indices: a replay's update stops where the neighbourhood's weight is 0."""
    index = _lattice_index(shape)[0]
    order = np.argsort(index, axis=1, kind="stable")
    return order, np.take_along_axis(index, order, axis=1)


def learn_steps(learner, n: int, x: np.ndarray | None = None):
    """Take n learning steps of `learner` in compiled code; returns the last step's Movement fields
    (vmc.model.learner.Movement(*fields): this module does not import vmc.model.learner, which imports it).

    x (K, 3): the one step's targets (n must be 1), else drawn from the training generators
    exactly as `WorkSpace.sample_each` draws them step by step.
    """
    cfg, world = learner.config, learner.world
    K, L = learner.K, learner.L
    ws = cfg.workspace
    if x is None:
        rngs = learner.train_rngs
        targets = ws.sample(rngs[0], n)[:, None] if K == 1 else np.stack([ws.sample(rng, n) for rng in rngs], axis=1)
    else:
        targets = np.asarray(x, dtype=float).reshape(1, K, 3)
    sch = cfg.schedules
    cached = getattr(learner, "_kernel_schedules", None)
    if cached is None or cached[0] is not sch:  # by identity: cheap (set_schedules makes a new one)
        cached = sch, np.array([(x.initial, x.final, x.t_max, getattr(x, "knee_t", 1.0), getattr(x, "knee_progress", 0.0))
                                for x in (sch.eps, sch.eps_out, sch.sigma, sch.sigma_out)])
        learner._kernel_schedules = cached
    schedules = cached[1]
    limit = -1.0 if cfg.max_theta_step is None else float(cfg.max_theta_step)
    last, last_s = np.empty((K, 12 + 2 * L)), np.empty(K, dtype=np.int64)
    d2i, d2_size = _lattice_index(tuple(cfg.lattice_shape))
    world_args = world_arrays(world)
    res = learner.redundancy
    if res is not None:
        if res.explore:
            normals = np.stack([rng.standard_normal((n, L)) for rng in res.rngs], axis=1)
        else:
            normals = np.zeros((n, K, L))
        last_P = np.empty((K, L, L))
        row_weights = np.ascontiguousarray(res.row_weights, dtype=float)

    rapid = learner.rapid
    if rapid is not None:  # the replays' uniform numbers, R a step per network from its own generator
        rapid.normalise_images(learner)  # (once, at the first step: here, before any thread moves a node)
        R = rapid.replays(learner)
        draws = np.stack([g.random((n, R)) for g in rapid.replay_rngs], axis=1) if R else np.zeros((n, K, 0))
        restarted, restarts = np.full(K, -1, dtype=np.int64), []
        order = _lattice_order(tuple(cfg.lattice_shape))

    def run(k: slice) -> None:
        done = 0
        while done < n:  # with rapid learning, in stretches between the fits of the self-models
            extra = ()
            if rapid is not None:
                rapid.before_step(learner, k)  # the fits due (NumPy), these networks' only
                extra = ((rapid.targets[k], np.ascontiguousarray(draws[done:, k]), _rapid_state(rapid, learner, k),
                          restarted[k], *order),)
            args = (learner.w[k], learner.theta[k], learner.A[k], learner.metric[k],
                    np.ascontiguousarray(targets[done:, k]), schedules, d2i, d2_size, int(learner.t) + done,
                    cfg.min_delta_v ** 2, limit, learner.guard_count[k], learner.unseen_count[k],
                    learner.diverged_at[k], *world_args, last[k], last_s[k])
            if res is None:
                done += learn(*args, *extra)
            else:
                done += learn_redundant(*args, res.B[k], row_weights[k], res.theta0, int(res.task_dim),
                                        res.null_gain, res.midrange_gain, res.explore,
                                        np.ascontiguousarray(normals[done:, k]), last_P[k], *extra)
            if rapid is not None:
                for j in np.flatnonzero(restarted[k] >= 0) + (k.start or 0):
                    restarts.append((int(j), int(restarted[j])))
                restarted[k] = -1

    _per_network(K, n * K >= _PARALLEL_STEPS, run)
    if res is not None:
        res.last_projector, res._B_star = last_P, None
    if rapid is not None:  # in the order the NumPy rule finds them, whatever the threads did
        rapid.restarts.extend(sorted(restarts, key=lambda r: (r[1], r[0])))
    return (targets[-1].copy(), last[:, :4], last_s, last[:, 12:12 + L], last[:, 4:8],
                    last[:, 12 + L:], last[:, 8:12])


def position(learner, u: np.ndarray, corrections: int, network: slice | None = None):
    """`vmc.model.learner.position` for the learner's own world, compiled: ((winner, thetas, seen), true
    ends (C + 1, K, M, 3)); the first is vmc.model.learner.Positioning's fields."""
    k = slice(None) if network is None else network
    w, theta, A, metric = learner.w[k], learner.theta[k], learner.A[k], learner.metric[k]
    u = np.ascontiguousarray(u, dtype=float)
    K, M = u.shape[:2]
    L = theta.shape[2]
    winner = np.empty((K, M), dtype=np.int64)
    thetas, seen, ends = np.empty((corrections + 1, K, M, L)), np.empty((corrections + 1, K, M, 4)), \
        np.empty((corrections + 1, K, M, 3))
    reach_many(w, theta, A, metric, u, int(corrections), *world_arrays(learner.world), winner, thetas, seen, ends)
    return (winner, thetas, seen), ends


def errors(learner, targets: np.ndarray, corrections: int) -> np.ndarray:
    """`vmc.model.evaluation.positioning_error` for the learner's own world, compiled: (K, C + 1)."""
    targets = np.ascontiguousarray(targets, dtype=float)
    K, M = targets.shape[:2]
    out = np.empty((K, corrections + 1))
    world_args = world_arrays(learner.world)

    def run(k: slice) -> None:
        position_errors(learner.w[k], learner.theta[k], learner.A[k], learner.metric[k], targets[k],
                        int(corrections), *world_args, out[k])

    _per_network(K, K * M >= _PARALLEL_TARGETS, run)
    return out
