"""The Kohonen lattice: node coordinates r and the neighbourhood h_rs = exp(-|r - s|² / 2σ²)."""

from __future__ import annotations

import numpy as np


def lattice_coordinates(shape: tuple[int, int, int]) -> np.ndarray:
    """Integer lattice coordinates (N, 3) of the nodes, C order (last axis fastest)."""
    return np.stack(np.meshgrid(*(np.arange(n) for n in shape), indexing="ij"), -1).reshape(-1, 3)


def squared_lattice_distances(shape: tuple[int, int, int]) -> np.ndarray:
    """|r - s|² for all node pairs, (N, N)."""
    r = lattice_coordinates(shape).astype(float)
    return ((r[:, None, :] - r[None, :, :]) ** 2).sum(-1)


def neighbourhood(d2_to_winner: np.ndarray, sigma: float) -> np.ndarray:
    """h_rs for squared lattice distances to the winner; σ = 0 gives 1 at s and 0 elsewhere."""
    if sigma <= 0:
        return (d2_to_winner == 0).astype(float)
    return np.exp(d2_to_winner * (-0.5 / (sigma * sigma)))


def lattice_edges(shape: tuple[int, int, int]) -> np.ndarray:
    """Index pairs (E, 2) of lattice neighbours (|r - s| = 1), for drawing the net."""
    index = np.arange(int(np.prod(shape))).reshape(shape)
    pairs = []
    for axis in range(3):
        a = np.take(index, np.arange(shape[axis] - 1), axis=axis)
        b = np.take(index, np.arange(1, shape[axis]), axis=axis)
        pairs.append(np.stack([a.ravel(), b.ravel()], -1))
    return np.concatenate(pairs)
