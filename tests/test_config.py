"""Schedules in closed form and refused configurations."""

import math

import pytest

from vmc.model.config import Config, ConfigError, InitConfig, Schedule, Schedules, WorkSpace
from vmc.world.cameras import PinholeCamera, StereoPair


@pytest.mark.parametrize("field, initial, final", [
    ("eps", 1.0, 0.005), ("eps_out", 0.9, 0.5), ("sigma", 3.0, 0.1), ("sigma_out", 2.0, 0.05)])
def test_book_schedules_in_closed_form(field, initial, final):
    s = getattr(Schedules(), field)
    assert (s.initial, s.final, s.t_max) == (initial, final, 10_000)
    assert s(0) == pytest.approx(initial)
    assert s(5000) == pytest.approx(math.sqrt(initial * final))
    assert s(2500) == pytest.approx(initial * (final / initial) ** 0.25)
    assert s(10_000) == pytest.approx(final)
    assert s(25_000) == pytest.approx(final)  # held past t_max
    # Arrays give the same numbers as scalars.
    assert s([0, 5000, 20_000]).tolist() == pytest.approx([s(0), s(5000), s(20_000)])


def test_zero_schedule_means_no_cooperation():
    s = Schedule(0, 0, 10_000, "sigma_out")
    assert s(0) == 0 and s(7000) == 0


@pytest.mark.parametrize("initial, final, t_max, message", [
    (-1, 0.1, 10_000, "must be >= 0"),
    (0, 0.1, 10_000, "both be > 0, or both 0"),
    (1, 0.1, 0, "t_max must be > 0"),
    (float("nan"), 0.1, 10_000, "finite"),
    ("big", 0.1, 10_000, "must be a number"),
])
def test_impossible_schedules(initial, final, t_max, message):
    with pytest.raises(ConfigError, match=message):
        Schedule(initial, final, t_max, "sigma")


def test_schedules_from_values():
    s = Schedules.from_values(t_max=5000, sigma_out_initial=0, sigma_out_final=0)
    assert s.sigma_out(100) == 0 and s.eps.t_max == 5000 and s.eps(0) == 1.0
    with pytest.raises(ConfigError, match="unknown schedule values"):
        Schedules.from_values(epsilon_initial=1)
    with pytest.raises(ConfigError, match=r"eps must lie in \[0, 1\]"):
        Schedules.from_values(eps_initial=2)


@pytest.mark.parametrize("make, message", [
    (lambda: Config(lattice_shape=(0, 12, 4)), "lattice_shape must be >= 1"),
    (lambda: Config(lattice_shape=(7, 12)), "3 sizes"),
    (lambda: Config(lattice_shape=(7, 12.5, 4)), "whole number"),
    (lambda: Config(seeds=()), "at least one seed"),
    (lambda: Config(seeds=(-1,)), "seed must be >= 0"),
    (lambda: Config(metric="manhattan"), "unknown metric"),
    (lambda: Config(max_theta_step=0), "max_theta_step must be > 0"),
    (lambda: InitConfig(kind="magic"), "unknown init kind"),
    (lambda: InitConfig(a_range=-1), "a_range must be >= 0"),
    (lambda: WorkSpace(low=(0, 0, 0), high=(1, 0, 1)), "must exceed low"),
    (lambda: Config(cameras=StereoPair((PinholeCamera((0.7, 0, 0.12), (1.5, 0, 0.12)),
                                        PinholeCamera((0.3, 1, 0.25), (0.3, 0, 0.2))))),
     "cannot see the whole work space"),
])
def test_impossible_configs(make, message):
    with pytest.raises(ConfigError, match=message) as info:
        make()
    assert "\n" not in str(info.value)


def test_book_config():
    book = Config.book()
    assert book.init.kind == "book" and book.init.a_scale == 10
    assert book.metric == "euclidean" and book.max_theta_step is None
    assert Config().init.a_scale == 1
