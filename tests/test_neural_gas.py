"""The neural-gas input map: rank-based neighbourhoods in camera space, the same output learning."""

import numpy as np
import pytest

from vmc import Config, ConfigError, Learner, positioning_error
from vmc.beyond.neural_gas import GasConfig, rank_neighbourhood, ranks


def test_ranks_order_nodes_by_distance():
    d2 = np.array([[0.3, 0.1, 0.9, 0.2], [5.0, 4.0, 3.0, 2.0]])
    assert ranks(d2).tolist() == [[2, 0, 3, 1], [3, 2, 1, 0]]
    h = rank_neighbourhood(ranks(d2), 2.0)
    assert np.allclose(h[0], np.exp(-np.array([2, 0, 3, 1]) / 2.0))
    assert rank_neighbourhood(ranks(d2), 0.0).tolist() == [[0, 1, 0, 0], [0, 0, 0, 1]]


def test_one_gas_step_moves_every_node_by_its_rank():
    config = Config(lattice_shape=(30, 1, 1), seeds=(0,), input_map="gas")
    learner = Learner(config)
    w0 = learner.w.copy()
    learner.step(1)
    u = learner.last.u[0]
    d = w0[0] - u
    k = ranks((d * d * learner.metric[0]).sum(-1)[None])[0]
    lam, _ = config.gas.schedules(30, 10_000)
    expected = w0[0] + config.schedules.eps(0) * np.exp(-k / lam(0))[:, None] * (u - w0[0])
    assert np.allclose(learner.w[0], expected)
    assert learner.last.winner[0] == int(np.argmin(k))


def test_gas_options_are_checked():
    with pytest.raises(ConfigError):
        Config(input_map="tree")
    with pytest.raises(ConfigError):
        GasConfig(lambda_initial=10, lambda_final=0)
    with pytest.raises(ConfigError):
        GasConfig(lambda_out_initial=-1)
    lam, lam_out = GasConfig().schedules(168, 10_000)
    assert lam(0) == pytest.approx(15) and lam_out(10_000) == pytest.approx(0.01)


def test_a_neural_gas_learns_to_reach():
    learner = Learner(Config(lattice_shape=(100, 1, 1), seeds=(0, 1), input_map="gas"))
    before = positioning_error(learner, 300)[:, 1]
    learner.step(2000)
    after = positioning_error(learner, 300)[:, 1]
    assert np.all(after < 0.1 * before) and np.all(after < 0.02)
