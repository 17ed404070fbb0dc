"""Sizes that do not fit this machine are refused before anything is allocated, in one line that
names the value, the memory it would need and the limit (vmc.core.limits). Rows of docs/bad-input.md."""

from __future__ import annotations

import re

import pytest

from vmc import Config, ConfigError
from vmc.core import limits
from vmc.cli import main

GIB = 1 << 30


@pytest.fixture
def four_gib(monkeypatch):
    """A machine with 4 GiB available (2 GiB may be planned): the same lines everywhere."""
    monkeypatch.setattr(limits, "available_memory", lambda: 4 * GIB)


SIZES = [
    (["curve", "--seeds", "1000000000"], "--seeds 1000000000: 1 000 000 000 networks of 336 nodes need 231 TiB for "
                                         "their state; at most 8 437 fit here"),
    (["curve", "--seeds", "1180591620717411303424"], "--seeds 1180591620717411303424: 1.18e+21 networks"),
    (["curve", "--steps", "99999999999999999999"], "--steps 99999999999999999999: 1e+18 evaluations of 8 networks need "
                                                   "125 EiB for the curve"),
    (["curve", "--lattice", "64x64x64"], "--lattice 64x64x64: 262 144 nodes need 2 TiB for the lattice distances; "
                                         "at most 8 192 nodes fit here"),
    (["curve", "--lattice", "1000x1000x1000"], "--lattice 1000x1000x1000: 1 000 000 000 nodes need 27.8 EiB"),
    (["curve", "--eval-targets", "100000000"], "--eval-targets 100000000: 100 000 000 evaluation targets for 8 networks "
                                               "of 336 nodes need 4.11 TiB; at most 47 527 fit here"),
    (["curve", "--input-map", "gas", "--nodes", "1000000"], "--nodes 1000000: 1 000 000 nodes need 29.1 TiB"),
    (["path", "--points", "1000000000"], "--points 1000000000: 1 000 000 000 path points need 5.84 TiB; at most "
                                         "334 290 fit here"),
    (["compare", "book", "--seeds", "100000000"], "--seeds 100000000: 100 000 000 networks"),
]


@pytest.mark.parametrize("argv, message", SIZES, ids=[" ".join(a[1:]) for a, _ in SIZES])
def test_sizes_beyond_this_machine_are_one_line(argv, message, four_gib, capsys, tmp_path):
    out = tmp_path / "out"
    code = main(argv[:1] + ["--out", str(out)] + argv[1:])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and err.startswith("vmc: error: "), err
    assert message in err, err
    assert re.search(r"need [\d.]+ [KMGTPEZY]?i?B", err)
    assert not out.exists()  # refused before the output folder is made


def test_the_configuration_itself_refuses_what_does_not_fit(four_gib):
    with pytest.raises(ConfigError, match=r"lattice_shape \(64, 64, 64\): 262 144 nodes need 2 TiB"):
        Config(lattice_shape=(64, 64, 64))
    with pytest.raises(ConfigError, match=r"100000 seeds: 100 000 networks of 336 nodes need 23.7 GiB"):
        Config(seeds=tuple(range(100_000)))
    Config(lattice_shape=(16, 16, 16), seeds=(0, 1))  # a large run that fits is fine


def test_a_urdf_with_too_many_joints_for_the_scene_is_one_line(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(limits, "available_memory", lambda: GIB // 4)  # a small machine: a short chain will do
    links = 80
    body = "".join(f'<link name="l{i}"/>' for i in range(links + 1))
    body += "".join(f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
                    f'<origin xyz="0 0 0.001"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" '
                    f'velocity="1"/></joint>' for i in range(links))
    urdf = tmp_path / "chain.urdf"
    urdf.write_text(f'<?xml version="1.0"?><robot name="chain">{body}</robot>')
    code = main(["curve", "--out", str(tmp_path / "o"), "--urdf", str(urdf), "--ee-link", f"l{links}",
                 "--auto-scene", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert "arm chain: 80 joints need 593 MiB to sample 20 000 poses; at most 16 joints fit here" in err


def test_the_limits_read_this_machine():
    assert limits.available_memory() > 0
    assert limits.size_text(1.5 * 2**40) == "1.5 TiB" and limits.count_text(262144) == "262 144"
