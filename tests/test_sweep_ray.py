"""vmc sweep on a real Ray cluster: a local one of 2 CPUs (ray.init(num_cpus=2)), started once here.

The same sweep gives the same table, byte for byte, on Ray as on the local engine, and a Ray worker
that dies (SIGKILL) has its task retried. Locally these tests skip without Ray and say how to
install it; in CI (CI=true) they fail instead.
"""

from __future__ import annotations

import os

import pytest

from test_sweep import TINY, spec_of, table_bytes
from vmc.cli import main
from vmc.experiments.sweep import run_sweep
from vmc.experiments.sweep_engines import KILL_ENV, RAY_HINT

pytestmark = pytest.mark.cluster


@pytest.fixture(scope="module")
def cluster():
    try:
        import ray
    except ImportError:
        message = f"Ray is not installed: {RAY_HINT}"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(message)
        pytest.skip(message)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def local_table(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    run_sweep(spec_of(TINY), out, workers=2, plot=False, progress=False, log=lambda *_: None)
    return table_bytes(out)


def test_ray_gives_the_local_engines_table(cluster, local_table, tmp_path):
    result = run_sweep(spec_of(TINY), tmp_path, engine="ray", plot=False, progress=False, log=lambda *_: None)
    assert result.ran == 12 and result.counts()["ok"] == 12
    assert table_bytes(tmp_path) == local_table
    assert cluster.is_initialized()  # a cluster the sweep did not start stays up


def test_a_ray_worker_that_dies_has_its_task_retried(cluster, local_table, tmp_path, monkeypatch):
    monkeypatch.setenv(KILL_ENV, str(tmp_path / "killed"))
    result = run_sweep(spec_of(TINY), tmp_path / "out", engine="ray", plot=False, progress=False,
                       log=lambda *_: None)
    assert (tmp_path / "killed").exists() and result.counts()["ok"] == 12
    assert table_bytes(tmp_path / "out") == local_table


def test_ray_resumes_a_local_sweep(cluster, local_table, tmp_path):
    small = TINY.replace("count = 2", "count = 1")
    run_sweep(spec_of(small), tmp_path, workers=1, plot=False, progress=False, log=lambda *_: None)
    result = run_sweep(spec_of(TINY), tmp_path, engine="ray", plot=False, progress=False, log=lambda *_: None)
    assert (result.reused, result.ran) == (6, 6)
    assert table_bytes(tmp_path) == local_table


def test_the_command_on_ray(cluster, tmp_path, capsys):
    path = spec_of(TINY, tmp_path)
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--engine", "ray", "--quiet", "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert "12 to run on ray with 2 worker(s)" in out and "12 ok, 0 diverged, 0 failed" in out
