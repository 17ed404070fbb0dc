"""A self-model fitted from experience: where the cameras see the hand for any command (issues 15, 25).

Every move the learner makes is an example (θ_j, v_j) of its camera-space forward map v = f(θ).
The map's form follows from what the learner is — a serial chain of turning or sliding joints,
seen by two pinhole cameras — and its numbers are fitted from the moves (vmc.beyond.chain: six
numbers per joint, three for the hand, twelve per camera, about 30 for the 3-joint arm and 46 for
a 7-joint one). Nothing here uses a segment length, a camera pose or a 3-D position: only the
commanded angles, the images, and which joints turn or slide (the learner's own commands say).

How it is used (vmc.beyond.rapid): before each gross move enters the fit, the model predicts where
the cameras will see it. While its median miss over the last 50 moves is below `model_trust` times
the network's own (|u − v_i|) — or, with image noise, below `model_noise_trust` times the noise it
measured in its own fit — the network trusts it, and after the book's step 8 the nodes move their
poses one Gauss-Newton step towards their w_r, θ_r += J⁺ (w_r − f(θ_r)) (at most `model_step`
rad), and their maps onto the model's inverse Jacobian, A_r += J⁺ (I − J A_r) (J⁺ in the learner's
camera metric; for a redundant arm this keeps A_r's null-space part). Which nodes: all after a
refit; else those whose pose and map the book's step 8 moved by at least `model_dirty` of their way
towards the winner's estimates, or whose w_r the input map (and the replayed targets) moved by
`model_drift` of the network's typical gross miss, since they last moved onto the model; and
`model_sweep`'s share of all in turn, so that every node does again within that many steps. (Every
node every step learns the same — benchmarks/rapid_ideas.py — with all nodes' work in every step;
these are a few dozen a step once step 8's neighbourhood has narrowed.) A due node the model sees
more than `model_stuck` typical gross misses from its w_r first takes its best lattice neighbour's
pose carried to it (`_borrow`).

The fit. The last `model_moves` seen moves are kept (commanded angles and images). A model is
fitted when the moves seen since it started have grown by `model_growth` (a quarter; at least 4
moves) since its last fit: Levenberg-Marquardt on their image errors from the last fit's numbers,
so the fit grows with the data (with image noise, more moves average more of it away), ever more
rarely (some 30 fits in 10 000 steps). The first fit starts from random chains
(vmc.beyond.chain.fit_afresh: up to three, each network from its own generator), and so does
every refit while the model is not trusted, the best fit kept. The fit's mean squared error per
image coordinate, over the degrees of freedom left (n_free), is the image noise it measures: the
trust test and the check below scale with it.

A trusted model that misses a move by more than `model_trust` times the network's miss and
`model_noise_fail` times that noise has seen a change of the arm or a camera: it forgets its moves
at once and refits from its last numbers on the new ones (from a random chain too if those fit
badly), before inconsistent moves spoil it. Images are centred and scaled (`centre`, `scale` per
coordinate, from where the learner's nodes are at its first step) before they enter the fit.
"""

from __future__ import annotations

import numpy as np

from . import chain as _chain

_RING = 50  # the last predictions (and gross misses) the trust test looks at
_CHECKED = 10  # predictions a model makes before it may be trusted
_BAD_FIT = 0.02  # image error (rms, in image spreads) of a trusted model's refit above which random chains are tried
_EXACT = 1e-9  # ... and below which a random chain's fit ends the search (ideal cameras: the arm itself)
_STARTS = 3  # random chains tried per fit while the model is not trusted
_REFIT_ITERATIONS = 10  # Levenberg-Marquardt steps of a refit from the last numbers, at most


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


def first_fit_moves(L: int) -> int:
    """Moves kept before a first fit: half the numbers the images determine (4 equations a move)."""
    return max(12, _chain.n_free(L) // 2)


class SelfModel:
    """The self-model's part of `vmc.beyond.rapid.RapidLearning` (a mixin: its state lives on that
    object, so that a saved map keeps it with the rest).

    State, K networks: rot (K, L, 3, 3), shift (K, L, 3), tip (K, 3), cams (K, 2, 3, 4) the fitted
    chain and cameras (NaN before the first fit); has_model (K,) fitted to the moves since it last
    started afresh (its numbers are kept when it does, for the next fit to start from); noise (K,)
    the image noise the last fit measured (per normalised coordinate; 0 until measured);
    moves_theta (K, B, L), moves_v (K, B, 4) a ring of the last B = model_moves seen moves (images
    normalised) and moves_count (K,) how many entered it since the model last started afresh;
    next_fit (K,) the count at which it is fitted next; model_errors (K, 50) its last predictions'
    misses, checked (K,) how many it made since it started afresh, trusted (K,); stale (K,)
    refitted since the nodes last moved onto it; dirty (K, N) the weights of step 8 on each node
    since it last did, drift (K, N) how far its w_r moved since (in the learner's metric);
    w_before (K, N, 4) the nodes' w_r at the start of this step (None between steps);
    model_since (K,) the step it last started afresh; restarts [(network, step)] where a trusted
    model missed; model_rngs one generator per network (the random chains of its fits).
    """

    def _init_self_model(self, K: int, N: int, L: int, seeds) -> None:
        B = self.config.model_moves
        self.centre, self.scale = np.full((K, 4), np.nan), np.full((K, 4), np.nan)  # set at the first step
        self.rot, self.shift = np.full((K, L, 3, 3), np.nan), np.full((K, L, 3), np.nan)
        self.tip, self.cams = np.full((K, 3), np.nan), np.full((K, 2, 3, 4), np.nan)
        self.has_model = np.zeros(K, dtype=bool)
        self.noise = np.zeros(K)
        self.moves_theta, self.moves_v = np.zeros((K, B, L)), np.zeros((K, B, 4))
        self.moves_count = np.zeros(K, dtype=np.int64)
        self.next_fit = np.full(K, first_fit_moves(L), dtype=np.int64)
        self.model_errors = np.full((K, _RING), np.nan)
        self.checked = np.zeros(K, dtype=np.int64)
        self.trusted = np.zeros(K, dtype=bool)
        self.stale = np.zeros(K, dtype=bool)
        self.dirty, self.drift = np.zeros((K, N)), np.zeros((K, N))
        self.w_before = None
        self.model_since = np.zeros(K, dtype=np.int64)
        self.restarts: list[tuple[int, int]] = []
        self.model_rngs = [np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(5,))) for seed in seeds]

    def chain(self, k: int, prismatic) -> _chain.Chain:
        """Network k's fitted chain and cameras."""
        return _chain.Chain(self.rot[k], self.shift[k], self.tip[k], self.cams[k], prismatic)

    def _restart(self, k: int, t: int) -> None:
        """Forget network k's moves and predictions (keeping its numbers as the next fit's start)."""
        self.moves_count[k], self.next_fit[k] = 0, first_fit_moves(self.rot.shape[1])
        self.model_errors[k], self.checked[k], self.trusted[k], self.model_since[k] = np.nan, 0, False, t
        self.has_model[k] = False  # until refitted on moves of the arm as it is now

    # --- before a step: the fits that are due ---------------------------------------------

    def fits_due(self, learner, networks=slice(None)) -> np.ndarray:
        """(K,) networks whose model is to be fitted before this step (of `networks`: False elsewhere)."""
        due = np.zeros(len(self.next_fit), dtype=bool)
        due[networks] = (self.moves_count[networks] >= self.next_fit[networks]) & ~learner.diverged[networks]
        return due

    def fit_models(self, learner, networks=slice(None)) -> None:
        """Fit every network's model that is due (of `networks`; each from its own moves and
        generator, and writing only its own rows: networks may be fitted in threads)."""
        prismatic = np.asarray(learner.world.arm.prismatic, dtype=bool)
        c, L = self.config, learner.L
        for k in np.flatnonzero(self.fits_due(learner, networks)):
            n = int(min(self.moves_count[k], c.model_moves))
            theta, v = self.moves_theta[k, :n], self.moves_v[k, :n]
            best, cost = None, np.inf
            if np.isfinite(self.rot[k]).all():  # the last numbers: a good start after a change
                best, cost = _chain.fit(self.chain(k, prismatic), theta, v, _REFIT_ITERATIONS)
            # None yet, or not trusted (the last numbers may be a poor minimum: an 8-joint arm's first
            # fits find one now and then), or it fits badly: from random chains too, the best kept
            # (unless the last numbers fit to the arithmetic's precision: nothing is left to find).
            if not (cost <= _EXACT ** 2 * v.size or (self.trusted[k] and cost <= _BAD_FIT ** 2 * v.size)):
                trial, trial_cost = _chain.fit_afresh(self.model_rngs[k], prismatic, theta, v, _STARTS, _EXACT)
                if trial_cost < cost:
                    best, cost = trial, trial_cost
            if best is None or not np.isfinite(cost):
                self.next_fit[k] = self.moves_count[k] + max(4, int(c.model_growth * self.moves_count[k]))
                continue
            self.rot[k], self.shift[k], self.tip[k], self.cams[k] = best.rot, best.shift, best.tip, best.cams
            free = 4 * n - _chain.n_free(L)
            self.noise[k] = np.sqrt(cost / free) if free > 0 else 0.0  # (first_fit_moves: free > 0)
            self.has_model[k], self.stale[k] = True, True
            self.next_fit[k] = self.moves_count[k] + max(4, int(c.model_growth * self.moves_count[k]))

    # --- after a step: check, remember, trust, use -----------------------------------------

    def normalise_images(self, learner) -> None:
        """Fix the images' centre and scale (per coordinate) from where the nodes are, once: at the
        first step, before it."""
        if np.isnan(self.centre).all():
            self.centre[:], self.scale[:] = learner.w.mean(1), learner.w.std(1) + 1e-12

    def _normalised(self, v: np.ndarray) -> np.ndarray:
        return (v - self.centre) / self.scale

    def _noise_norm(self, metric: np.ndarray) -> np.ndarray:
        """(K,) the measured image noise as a miss in the learner's metric (RMS over 4 coordinates)."""
        return self.noise * np.sqrt((metric * self.scale * self.scale).sum(-1))

    def model_after_step(self, learner, move, fired: np.ndarray, moved: np.ndarray | None) -> None:
        """This step's part of the self-model (see the module docstring); moved (K, N) the weights of
        step 8's updates of θ_r and A_r (None: none)."""
        c, t, m = self.config, learner.t, learner.metric
        prismatic = np.asarray(learner.world.arm.prismatic, dtype=bool)
        self.normalise_images(learner)
        # At an alarm of fast re-learning, start afresh — unless the model noticed the change itself
        # and did so within the last 50 steps (it notices at the first move; the alarm comes ~10 later).
        for k in np.flatnonzero(fired & (t - self.model_since >= _RING)):
            self._restart(k, t)
        active = ~learner.diverged
        typical = self._typical_miss()
        noise = self._noise_norm(m)
        check = self.has_model & active
        if check.any():
            with np.errstate(all="ignore"):
                predicted = _chain.project(self.cams, _chain.forward(self.rot, self.shift, self.tip, prismatic,
                                                                     move.theta_gross))
                err = (predicted - self._normalised(move.v_gross)) * self.scale
                now = np.where(check, np.sqrt(np.einsum("ki,ki,ki->k", err, err, m)), np.nan)
            self.model_errors[:, t % _RING] = np.where(check, now, self.model_errors[:, t % _RING])
            self.checked += check & np.isfinite(now)
            # A trusted model that misses this move by more than it may: the arm or a camera changed.
            with np.errstate(invalid="ignore"):
                failed = self.trusted & (now > np.maximum(c.model_trust * typical, c.model_noise_fail * noise))
            for k in np.flatnonzero(failed):
                self._restart(k, t)
                self.restarts.append((int(k), int(t)))
        self._remember_moves(move, active)
        error = nanmedian_rows(self.model_errors)
        with np.errstate(invalid="ignore"):
            self.trusted = (self.has_model & active & (self.checked >= _CHECKED)
                            & (error < np.maximum(c.model_trust * typical, c.model_noise_trust * noise)))
        if moved is not None:
            self.dirty += moved
        if self.w_before is not None:
            shift = learner.w - self.w_before
            self.drift += np.sqrt(np.einsum("kni,kni,ki->kn", shift, shift, m))
            self.w_before = None
        if self.trusted.any():
            self._project(learner, prismatic, typical)

    def _remember_moves(self, move, active) -> None:
        B = self.config.model_moves
        k = np.arange(len(active))
        for v, theta in ((move.v_gross, move.theta_gross), (move.v_final, move.theta_final)):
            seen = np.isfinite(v).all(-1) & np.isfinite(theta).all(-1) & active  # an unseen move teaches nothing
            slot = self.moves_count % B
            self.moves_theta[k, slot] = np.where(seen[:, None], theta, self.moves_theta[k, slot])
            self.moves_v[k, slot] = np.where(seen[:, None], self._normalised(v), self.moves_v[k, slot])
            self.moves_count += seen

    def projected_nodes(self, t: int, typical: np.ndarray) -> np.ndarray:
        """(K, N) the nodes that move onto the trusted models this step (their dirt and drift cleared);
        typical (K,) the networks' median gross miss."""
        c = self.config
        K, N = self.dirty.shape
        block = -(-N // c.model_sweep)  # every node in turn within model_sweep steps
        turn = np.zeros(N, dtype=bool)
        turn[(t * block + np.arange(block)) % N] = True
        with np.errstate(invalid="ignore"):
            moved = (self.dirty >= c.model_dirty) | (self.drift >= c.model_drift * typical[:, None])
        nodes = self.trusted[:, None] & (self.stale[:, None] | moved | turn)
        self.stale &= ~self.trusted
        self.dirty[nodes], self.drift[nodes] = 0.0, 0.0
        return nodes

    def _project(self, learner, prismatic, typical) -> None:
        """Where trusted, move the chosen nodes' θ_r one Gauss-Newton step towards w_r and A_r onto
        the model's inverse Jacobian (node by node: the arrays below are the due nodes' only)."""
        c = self.config
        k, r = np.nonzero(self.projected_nodes(learner.t, typical))
        if learner.gas is None:
            self._borrow(learner, k, r, prismatic, typical)
        theta, A, w, m = learner.theta[k, r], learner.A[k, r], learner.w[k, r], learner.metric[k]
        with np.errstate(all="ignore"):
            f, J = self._images(k, prismatic, theta, jacobian=True)
            Jp = inverse(J, m)  # (n, L, 4), in the camera metric
            d_theta = (Jp @ (w - f)[..., None])[..., 0]
            size = np.sqrt((d_theta * d_theta).sum(-1, keepdims=True))
            d_theta *= np.minimum(1.0, c.model_step / np.maximum(size, 1e-300))
            d_A = Jp @ (np.eye(4) - J @ A)
        ok = np.isfinite(d_theta).all(-1) & np.isfinite(d_A).all(axis=(-1, -2))
        learner.theta[k, r] += np.where(ok[..., None], d_theta, 0.0)
        learner.A[k, r] += np.where(ok[..., None, None], d_A, 0.0)

    def _images(self, k, prismatic, theta, jacobian: bool = False):
        """What the models of networks k (n,) say the cameras see at theta (n, ..., L), in image
        units; with jacobian, also d v / dθ (n, ..., 4, L)."""
        extra = (None,) * (theta.ndim - 2)
        rot, shift, tip, cams = (x[(k, *extra)] for x in (self.rot, self.shift, self.tip, self.cams))
        scale, centre = self.scale[(k, *extra)], self.centre[(k, *extra)]
        if not jacobian:
            return _chain.project(cams, _chain.forward(rot, shift, tip, prismatic, theta)) * scale + centre
        X, dX = _chain.forward(rot, shift, tip, prismatic, theta, derivatives=True)
        image, dimage = _chain.project(cams, X, derivatives=True)
        return image * scale + centre, (dimage @ dX) * scale[..., :, None]

    def _borrow(self, learner, k, r, prismatic, typical) -> None:
        """A node due (networks k, nodes r) whose pose the model sees more than `model_stuck` typical
        gross misses from its w_r takes its best lattice neighbour's pose carried to w_r along that
        neighbour's map, θ_n + A_n (w_r − w_n), where the model sees that closer to w_r (nodes of one
        network that started on different branches of the arm — elbow up and down — pull each other
        through step 8's cooperation, and one Gauss-Newton step at a time cannot cross over)."""
        m, w = learner.metric[k], learner.w[k, r]
        with np.errstate(all="ignore"):
            miss = np.sqrt((((self._images(k, prismatic, learner.theta[k, r]) - w) ** 2) * m).sum(-1))
            stuck = miss > self.config.model_stuck * typical[k]
        if not stuck.any():
            return
        k, r, m, w, miss = k[stuck], r[stuck], m[stuck], w[stuck], miss[stuck]
        near = lattice_neighbours(learner.coords)[r]  # (n, 6), -1 past the lattice's edge
        n = np.maximum(near, 0)
        theta, A, w_n = learner.theta[k[:, None], n], learner.A[k[:, None], n], learner.w[k[:, None], n]
        candidate = theta + (A @ (w[:, None] - w_n)[..., None])[..., 0]  # (n, 6, L), from the poses before any move
        with np.errstate(all="ignore"):
            seen = self._images(k, prismatic, candidate)
            cand = np.sqrt((((seen - w[:, None]) ** 2) * m[:, None]).sum(-1))
        cand = np.where((near >= 0) & np.isfinite(cand) & np.isfinite(candidate).all(-1), cand, np.inf)
        best = cand.argmin(-1)
        take = np.take_along_axis(cand, best[:, None], -1)[:, 0] < miss
        chosen = np.take_along_axis(candidate, best[:, None, None], -2)[:, 0]
        learner.theta[k[take], r[take]] = chosen[take]


def lattice_neighbours(coords: np.ndarray) -> np.ndarray:
    """(N, 6) each node's neighbours one lattice step away along an axis (-1 where the lattice ends)."""
    key = coords.tobytes()
    if _NEIGHBOURS.get("key") != key:
        N = len(coords)
        index = {tuple(c): i for i, c in enumerate(np.rint(coords).astype(int).tolist())}
        out = np.full((N, 6), -1, dtype=np.int64)
        for i, c in enumerate(np.rint(coords).astype(int).tolist()):
            for j, (axis, step) in enumerate((a, s) for a in range(3) for s in (-1, 1)):
                other = list(c)
                other[axis] += step
                out[i, j] = index.get(tuple(other), -1)
        _NEIGHBOURS.update(key=key, value=out)
    return _NEIGHBOURS["value"]


_NEIGHBOURS: dict = {}


def nanmedian_rows(x: np.ndarray) -> np.ndarray:
    """np.nanmedian(x, axis=1) of a (K, M) array, the same numbers 9 times faster for these small
    arrays (NumPy goes through masked arrays); NaN for a row without a number."""
    s = np.sort(x, axis=1)  # NaN last
    n = (~np.isnan(x)).sum(1)
    rows = np.arange(len(x))
    low, high = s[rows, np.maximum((n - 1) // 2, 0)], s[rows, n // 2]
    return np.where(n > 0, np.where(n % 2 == 1, low, (low + high) / 2), np.nan)
