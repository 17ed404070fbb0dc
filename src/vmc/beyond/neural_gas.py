"""The neural-gas input map (Martinetz, Berkovich & Schulten, 1993) instead of the Kohonen lattice.

The nodes have no lattice: for an input u, each node r is ranked by its distance to u in camera
space (k_r = 0 for the winner, 1 for the next nearest, ...), and the neighbourhood is
h_r = exp(-k_r / λ) for the input map (step 6) and h'_r = exp(-k_r / λ') for the output maps
(step 8) — the rest of the 8-step rule is unchanged. λ and λ' shrink like the other schedules,
x(t) = x_i (x_f / x_i)^(t / t_max); λ = 0 means the winner alone.

`GasConfig` holds the two schedules; `NeuralGas` computes the neighbourhoods for the learner.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..core.schedules import Schedule


@dataclasses.dataclass(frozen=True)
class GasConfig:
    """λ (input map) and λ' (output maps) of the neural gas, in ranks (number of nodes).

    The defaults come from a small scan (8 seeds, 6000 steps, N = 336, median error after one
    correction): λ_i, λ'_i = 30, 10 gave 0.00110; 100, 30: 0.00130; 300, 100: 0.00171; 30, 3:
    0.00130; 10, 3: 0.00176 (the lattice: 0.00098). Both end with the winner nearly alone.
    """

    lambda_initial: float = 30.0
    lambda_final: float = 0.01
    lambda_out_initial: float = 10.0
    lambda_out_final: float = 0.01
    scale_with_nodes: bool = True  # λ_i, λ'_i scale with N / 336 for other node counts

    def __post_init__(self):
        # Schedule validates: finite, >= 0, both 0 or both > 0.
        Schedule(self.lambda_initial, self.lambda_final, name="gas lambda")
        Schedule(self.lambda_out_initial, self.lambda_out_final, name="gas lambda_out")

    def schedules(self, n_nodes: int, t_max: float):
        f = n_nodes / 336 if self.scale_with_nodes else 1.0
        lam = Schedule(self.lambda_initial * f if self.lambda_initial else 0.0,
                       self.lambda_final if self.lambda_initial else 0.0, t_max, "gas lambda")
        lam_out = Schedule(self.lambda_out_initial * f if self.lambda_out_initial else 0.0,
                           self.lambda_out_final if self.lambda_out_initial else 0.0, t_max, "gas lambda_out")
        return lam, lam_out


def ranks(dist2: np.ndarray) -> np.ndarray:
    """Rank of every node by distance, (K, N) -> (K, N) floats; 0 for the winner."""
    order = np.argsort(dist2, axis=-1, kind="stable")
    r = np.empty_like(order)
    np.put_along_axis(r, order, np.arange(dist2.shape[-1])[None, :], axis=-1)
    return r.astype(float)


def rank_neighbourhood(k: np.ndarray, lam: float) -> np.ndarray:
    """h = exp(-k / λ); λ = 0 gives 1 for the winner and 0 elsewhere."""
    if lam <= 0:
        return (k == 0).astype(float)
    return np.exp(k * (-1.0 / lam))


class NeuralGas:
    """Rank-based neighbourhoods for a learner with `n_nodes` nodes and the config's schedules."""

    def __init__(self, gas: GasConfig, n_nodes: int, t_max: float):
        self.gas = gas
        self.lam, self.lam_out = gas.schedules(n_nodes, t_max)

    def neighbourhoods(self, dist2: np.ndarray, t: float, schedules) -> tuple[np.ndarray, np.ndarray]:
        """ε h (K, N) for the input map and ε' h' (K, N) for the output maps, from distances (K, N).

        `schedules` (config.Schedules) gives ε(t) and ε'(t); σ and σ' are not used.
        """
        k = ranks(dist2)
        h = rank_neighbourhood(k, self.lam(t)) * schedules.eps(t)
        h_out = rank_neighbourhood(k, self.lam_out(t)) * schedules.eps_out(t)
        return h, h_out
