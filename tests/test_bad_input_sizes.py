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


def test_a_process_held_to_less_memory_than_the_machine_refuses_in_one_line(tmp_path):
    """Under `ulimit -v 2000000` (RLIMIT_AS, set in the child alone) a lattice that the machine's
    memory would take but the process's address space cannot is refused before anything is built,
    naming the limit (it once passed the check and died in a MemoryError traceback)."""
    import resource
    import subprocess
    import sys

    cap = 2 << 30

    def lower():
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))

    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "vmc.cli", "curve", "--out", str(out), "--lattice", "26x26x26",
                           "--seeds", "1", "--steps", "1", "--quiet"], preexec_fn=lower, capture_output=True,
                          text=True, timeout=120)
    err = done.stderr
    assert done.returncode == 2 and err.count("\n") == 1, err
    assert re.fullmatch(r"vmc: error: --lattice 26x26x26: 17 576 nodes need 9.21 GiB for the lattice distances; "
                        r"at most [\d ]+ nodes fit here[^\n]*\n", err), err
    if limits.machine_memory() > cap:  # the process's limit is the tighter one: named
        assert err.endswith("fit here (under this process's address-space limit, ulimit -v)\n"), err
        fit = int(re.search(r"at most ([\d ]+) nodes", err).group(1).replace(" ", ""))
        assert fit * fit * 32 <= cap // 2  # within half of what the limit leaves
    assert not out.exists()


@pytest.mark.parametrize("version", ["v1", "v2"])
def test_a_memory_cgroup_limit_holds_the_budget(tmp_path, version, monkeypatch):
    """The cgroup's limit (v2 memory.max, v1 memory.limit_in_bytes) less what it uses, plus the page
    cache it could reclaim; a parent's tighter limit counts too, "max" and v1's huge number do not."""
    proc = tmp_path / "proc"
    proc.mkdir()
    if version == "v2":
        (proc / "cgroup").write_text("0::/user.slice/job\n")
        base = tmp_path / "cg"
        (base / "user.slice" / "job").mkdir(parents=True)
        (base / "cgroup.controllers").write_text("memory\n")
        (base / "user.slice" / "memory.max").write_text("max\n")
        job = base / "user.slice" / "job"
        (job / "memory.max").write_text(str(3 * GIB))
        (job / "memory.current").write_text(str(GIB))
        (job / "memory.stat").write_text(f"anon 1\ninactive_file {GIB // 2}\n")
        name = "memory.max"
    else:
        (proc / "cgroup").write_text("5:cpu:/\n4:memory:/box/job\n0::/\n")
        base = tmp_path / "cg"
        job = base / "memory" / "box" / "job"
        job.mkdir(parents=True)
        (job / "memory.limit_in_bytes").write_text("9223372036854771712\n")  # no limit here
        (job.parent / "memory.limit_in_bytes").write_text(str(3 * GIB))
        (job.parent / "memory.usage_in_bytes").write_text(str(GIB))
        (job.parent / "memory.stat").write_text(f"cache 5\ntotal_inactive_file {GIB // 2}\n")
        name = "memory.limit_in_bytes"
    found = limits.cgroup_limits(str(base), str(proc))
    assert found == [(GIB * 5 // 2, f"this cgroup's memory limit, {name}")]
    monkeypatch.setattr(limits, "cgroup_limits", lambda: found)
    monkeypatch.setattr(limits, "machine_memory", lambda: 8 * GIB)
    monkeypatch.setattr(limits, "process_limits", lambda: [])
    assert limits.available_memory() == GIB * 5 // 2
    with pytest.raises(limits.LimitError, match=r"fit here \(under this cgroup's memory limit, memory\.[a-z_.]+\)$"):
        limits.check_lattice(100_000, "--nodes 100000")


def test_without_limits_the_machine_s_memory_is_the_budget(tmp_path, monkeypatch):
    (tmp_path / "cgroup").write_text("0::/\n")
    assert limits.cgroup_limits(str(tmp_path / "none"), str(tmp_path)) == []
    monkeypatch.setattr(limits, "machine_memory", lambda: 8 * GIB)
    monkeypatch.setattr(limits, "process_limits", lambda: [])
    monkeypatch.setattr(limits, "cgroup_limits", lambda: [])
    assert limits.available_memory() == 8 * GIB and limits.here() == "here"


def test_memory_that_runs_out_past_the_checks_is_one_line(monkeypatch, tmp_path, capsys):
    """The estimates are the big arrays, not every byte: a MemoryError they did not foresee is one
    line, status 1, not a traceback."""
    import vmc.experiments.curves as curves

    def short(*args, **kwargs):
        raise MemoryError("Unable to allocate 6.90 GiB for an array with shape (17576, 17576, 3) and data type float64")

    monkeypatch.setattr(curves, "run_curve", short)
    code = main(["curve", "--out", str(tmp_path / "o"), "--seeds", "1", "--steps", "1", "--quiet"])
    err = capsys.readouterr().err
    assert code == 1 and err == ("vmc: error: out of memory (Unable to allocate 6.90 GiB for an array with shape "
                                 "(17576, 17576, 3) and data type float64); try smaller sizes\n"), err
