"""vmc sweep: the SPEC, the runs, the local engine, determinism, failures as rows, resume after a kill.

Every sweep here is tiny (a 24-node lattice, a few hundred steps, 100 evaluation targets), so a
run takes a few hundredths of a second; what is checked is exact: tables byte for byte, row counts,
which runs ran. Nothing depends on timing: the kill test kills whenever the first part is on disk
and checks that the rerun runs exactly the runs that were not there.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

pq = pytest.importorskip("pyarrow.parquet")

from vmc import Config  # noqa: E402
from vmc.cli import main  # noqa: E402
from vmc.experiments.sweep import run_sweep  # noqa: E402
from vmc.experiments.sweep_engines import KILL_ENV, Batcher  # noqa: E402
from vmc.experiments.sweep_runs import (Protocol, Unit, make_units, run_unit,  # noqa: E402
                                        PointResolver)
from vmc.experiments.sweep_spec import Measures, spec_from_dict  # noqa: E402
from vmc.experiments.sweep_store import ResultStore, SweepError  # noqa: E402
from vmc.experiments.variants import Change, parse_variant, run_variant  # noqa: E402

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

SHORT = """
steps = 300
eval_every = 100
eval_targets = 100

[base.lattice]
shape = [3, 4, 2]
"""  # short runs of a 24-node lattice (top-level keys first: give seeds before it)

TINY = 'name = "tiny"\nseeds = 3\n' + SHORT + """
[grid]
"schedules.eps_out.initial" = [0.5, 0.9]

[sample]
count = 2
seed = 1
"schedules.sigma_out.final" = { log_uniform = [0.05, 1.0] }

[measure]
errors_at = [200]
movements_to = [20, 10]
"""


def spec_of(text: str, tmp_path: Path | None = None, name: str = "sweep.toml"):
    text = textwrap.dedent(text)
    if tmp_path is None:
        return spec_from_dict(tomllib.loads(text), source=name, text=text)
    path = tmp_path / name
    path.write_text(text)
    return path


def table_bytes(out: Path) -> bytes:
    return (out / "results.parquet").read_bytes()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The tiny sweep, uninterrupted, with one worker and every seed alone."""
    out = tmp_path_factory.mktemp("reference")
    result = run_sweep(spec_of(TINY), out, workers=1, lockstep=1, plot=False, progress=False, log=lambda *_: None)
    return out, result


# --- the SPEC ---------------------------------------------------------------------------------------


def test_points_are_given_points_times_grid_times_samples():
    spec = spec_of("""
        seeds = [4, 7]
        [[points]]
        variant = "default"
        [[points]]
        variant = "relearn"
        [grid]
        "lattice.shape" = [[3, 4, 2], [5, 5, 4]]
        "schedules.eps_out.final" = { log = [0.01, 1.0], count = 3 }
        [sample]
        count = 4
        "schedules.sigma_out.final" = { uniform = [0.1, 0.5] }
    """)
    assert spec.fields == ("variant", "lattice.shape", "schedules.eps_out.final", "schedules.sigma_out.final")
    assert len(spec.points) == 2 * 2 * 3 * 4 and spec.n_runs == 96 and spec.seeds == (4, 7)
    assert sorted({p["schedules.eps_out.final"] for p in spec.points}) == [0.01, 0.1, 1.0]  # tidy log spacing
    assert [a.log for a in spec.axes] == [False, False, True, False]
    assert spec.points[0] == {"variant": "default", "lattice.shape": [3, 4, 2], "schedules.eps_out.final": 0.01,
                              "schedules.sigma_out.final": spec.points[0]["schedules.sigma_out.final"]}


def test_sample_i_is_the_same_whatever_the_count_and_log_uniform_stays_in_range():
    def samples(count):
        return [p["schedules.eps_out.initial"] for p in spec_of(f"""
            [sample]
            count = {count}
            seed = 3
            "schedules.eps_out.initial" = {{ log_uniform = [0.001, 1.0] }}
        """).points]

    few, many = samples(5), samples(400)
    assert few == many[:5]
    x = np.log10(many)
    assert x.min() >= -3 and x.max() <= 0
    assert abs(np.mean(x) + 1.5) < 0.15 and np.std(x) > 0.7  # uniform in the log: mean -1.5, sd 0.87


BAD_SPECS = [
    ("stepz = 3", "sweep.toml: stepz is not a known key"),
    ("steps = 0", "sweep.toml: steps must be in [1, 1000000000], got 0"),
    ("seeds = [1, 1]", "sweep.toml: seeds must not repeat a seed"),
    ("[grid]\n\"schedules.epsout.initial\" = [0.5]", "grid.schedules.epsout.initial is not a known key"),
    ("[grid]\n\"nonsense\" = [1]", "grid.nonsense is not a field"),
    ("[grid]\n\"schedules.eps_out.initial\" = []", "grid.schedules.eps_out.initial must be a non-empty list"),
    ("[grid]\n\"schedules.eps_out.initial\" = [0.5, 1.5]",
     "sweep.toml: schedules.eps_out.initial must be in [0, 1], got 1.5 (point 1: schedules.eps_out.initial=1.5)"),
    ("[grid]\n\"lattice.shape\" = [[3, 4]]", "sweep.toml: lattice.shape must be three whole numbers"),
    ("[grid]\n\"learning.seeds\" = [[1]]", "grid.learning.seeds cannot vary"),
    ("[grid]\nrobot = [\"no_such_robot\"]", "unknown robot 'no_such_robot'"),
    ("[grid]\nvariant = [\"default\", \"turbo\"]", "unknown variant part 'turbo'"),
    ("[sample]\n\"schedules.eps.initial\" = { uniform = [0, 1] }", "sweep.toml: sample.count is missing"),
    ("[sample]\ncount = 2\n\"schedules.eps.initial\" = { log_uniform = [0, 1] }",
     "sample.schedules.eps.initial.log_uniform[0] must be > 0, got 0"),
    ("[sample]\ncount = 2\n\"schedules.eps.initial\" = { normal = [0, 1] }", "sample.schedules.eps.initial must be one of"),
    ("[grid]\nvariant = [\"default\"]\n[sample]\ncount = 1\nvariant = { choice = [\"book\"] }",
     "sample: variant is varied in [grid] already"),
    ("[change]\nkind = \"extend\"\nat = 900", "sweep.toml: change.at must be in [1, 300], got 900"),
    ("[change]\nkind = \"wobble\"\nat = 100", "change.kind must be one of 'extend', 'shift', 'none'"),
    ("[change]\nkind = \"shift\"\nat = 100\nshift = [1, 2]", "change.shift must be 5 numbers"),
    ("[measure]\nerrors_at = [500]", "measure.errors_at[0] must be in [0, 300], got 500"),
    ("[measure]\nplot = [\"speed\"]", "measure.plot[0] 'speed' is not a measure"),
    ("[base]\nrobots = \"ur5\"", "sweep.toml: base.robots is not a known key"),
    ("[base.learning]\nseeds = [1]", "base.learning.seeds is the sweep's"),
    ("[base]\nconfig = \"missing.toml\"", "base.config: config file not found"),
    ("[base.scene]\nworkspace = { low = [0.55, -0.35, 0], high = [0.65, 0.35, 0.23] }", "no point can run"),
]


@pytest.mark.parametrize("text, message", BAD_SPECS, ids=[m[:40] for _, m in BAD_SPECS])
def test_a_bad_spec_is_one_line_naming_the_field_and_nothing_is_written(text, message, tmp_path, capsys):
    path = spec_of("steps = 300\n" * ("steps" not in text) + text, tmp_path)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("vmc: error: ") and err.count("\n") == 1 and "Traceback" not in err
    assert message in err
    assert not out.exists()


def test_a_spec_that_is_not_toml_or_not_there(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("steps = = 3")
    for path, message in ((bad, "bad.toml: not valid TOML"), (tmp_path / "none.toml", "sweep SPEC not found")):
        assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1


def test_dry_run_lists_the_points(tmp_path, capsys):
    assert main(["sweep", str(spec_of(TINY, tmp_path)), "--out", str(tmp_path / "o"), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "4 point(s) x 3 seed(s) = 12 runs of 300 steps" in out and "point 3: schedules.eps_out.initial=0.9" in out
    assert not (tmp_path / "o").exists()


def test_a_variant_comes_first_and_the_specs_fields_on_top():
    spec = spec_of("""
        steps = 300
        [base]
        variant = "book"
        [base.init]
        a_range = 1e6
        [grid]
        variant = ["book", "lattice:24"]
    """)
    book, small = (p.config for p in PointResolver(spec).points())
    assert book.init.kind == "book" and book.init.a_range == 1e6 and book.metric == "euclidean"
    assert small.lattice_shape == (3, 4, 2) and small.init.a_range == 1e6 and small.metric == "balanced"


# --- the runs -----------------------------------------------------------------------------------------


PROTOCOL = Protocol(300, 100, 100, Measures(errors_at=(200,), movements_to=(20.0,)))


def same_rows(a: list[dict], b: list[dict]) -> bool:
    """Rows equal but for their keys, floats bit for bit (repr round-trips a float; NaN is 'nan')."""
    def text(rows):
        return repr([{k: v for k, v in r.items() if k != "key"} for r in rows])
    return text(a) == text(b)


def unit_of(config: Config, seeds, change=Change("none", 0)) -> Unit:
    return Unit(0, 0, config.with_seeds(seeds), change, PROTOCOL, tuple(f"k/{s}" for s in seeds))


@pytest.mark.parametrize("variant, arm", [("default", "arm3"), ("relearn", "arm3"), ("gas:24", "arm3"),
                                          ("sensor:256:centroid", "arm3"), ("sensor:256:centroid:0.3", "arm3"),
                                          ("relearn+sensor:512:center:0.5", "arm3"), ("default", "arm5"),
                                          ("rapid", "arm3"), ("rapid+relearn+sensor:512:centroid:0.3", "arm3")])
def test_a_seed_trained_with_others_is_the_seed_trained_alone(variant, arm):
    """The premise of lockstep units: every measure of every seed, bit for bit."""
    config = parse_variant(variant, Config(arm=arm, lattice_shape=(3, 4, 2)))[1]
    change = Change("extend", 200)
    together = run_unit(unit_of(config, (0, 1, 2), change))
    alone = [run_unit(unit_of(config, (s,), change))[0] for s in (0, 1, 2)]
    assert same_rows(together, alone)
    assert all(r["status"] == "ok" and np.isfinite(r["error_corr1_final"]) for r in together)


def test_the_seeds_of_a_point_share_learners_of_up_to_lockstep_networks():
    spec = spec_of("""
        steps = 300
        seeds = 4
        [grid]
        variant = ["default", "rapid"]
    """)
    resolver = PointResolver(spec)
    assert [len(u.keys) for u in make_units(resolver.points(), spec.seeds, set(), resolver.protocol, lockstep=8)] == [4, 4]
    assert [len(u.keys) for u in make_units(resolver.points(), spec.seeds, set(), resolver.protocol, lockstep=3)] == [3, 1, 3, 1]


def test_a_runs_measures_are_those_of_its_curve():
    """The table's numbers are vmc compare's: the same run through run_variant gives them."""
    config = Config(lattice_shape=(3, 4, 2))
    row = run_unit(unit_of(config, (2,), Change("extend", 200)))[0]
    curve = run_variant(config.with_seeds((2,)), 300, Change("extend", 200), 100, eval_targets=100,
                        evaluations=(200,)).curve
    assert row["error_corr1_final"] == curve.errors[-1, 0, 1]
    assert row["error_before_change"] == curve.at(200, extended=False)[0, 1]
    assert row["error_after_change"] == curve.at(200, extended=True)[0, 1]
    assert row["error_gross_t200"] == curve.at(200, extended=False)[0, 0]


# --- the local engine, determinism and failures -------------------------------------------------------


def test_the_table_is_the_same_with_any_workers_and_any_lockstep(reference, tmp_path):
    ref_out, ref = reference
    assert ref.ran == 12 and ref.reused == 0 and ref.counts() == {"ok": 12, "diverged": 0, "error": 0}
    run_sweep(spec_of(TINY), tmp_path, workers=2, lockstep=3, plot=False, progress=False, log=lambda *_: None)
    assert table_bytes(tmp_path) == table_bytes(ref_out)
    table = pq.read_table(ref_out / "results.parquet")
    assert table.num_rows == 12 and table.column("run").to_pylist() == list(range(12))
    assert table.column("seed").to_pylist() == [0, 1, 2] * 4
    assert table.schema.field("schedules.eps_out.initial").type == "double"
    errors = np.array(table.column("error_corr1_final").to_pylist())
    assert np.all((errors > 0) & (errors < 0.7))  # learnt something: the work space is 0.7 long


def test_failures_are_rows_with_their_reasons(tmp_path):
    spec = spec_of("seeds = 2\n" + SHORT + """
        [change]
        kind = "extend"
        at = 200
        [[points]]
        "change.extension" = 0.05
        variant = "default"
        "init.a_range" = 1.0
        [[points]]
        "change.extension" = -0.5
        variant = "default"
        "init.a_range" = 1.0
        [[points]]
        "change.extension" = 0.05
        variant = "book"
        "init.a_range" = 1e6
        [base.schedules]
        eps_out = { initial = 1.0, final = 1.0 }
        sigma_out = { initial = 100, final = 100 }
    """)
    result = run_sweep(spec, tmp_path, workers=2, plot=False, progress=False, log=lambda *_: None)
    rows = result.rows
    assert [r["status"] for r in rows[2:4]] == ["error", "error"]
    assert rows[2]["reason"] == "ValueError: extension -0.5 would make the last segment (0.3300) non-positive"
    assert np.isnan(rows[2]["error_corr1_final"])
    assert [r["status"] for r in rows[:2]] == ["ok", "ok"]
    diverged = [r for r in rows[4:] if r["status"] == "diverged"]
    assert diverged and all(r["reason"].startswith("learning diverged (seed") and r["diverged_at"] > 0
                            for r in diverged)
    assert "2 × ValueError: extension -0.5" in (tmp_path / "summary.md").read_text()


def test_a_dying_worker_is_replaced_and_its_runs_run_again(reference, tmp_path, monkeypatch):
    monkeypatch.setenv(KILL_ENV, str(tmp_path / "killed"))
    result = run_sweep(spec_of(TINY), tmp_path / "out", workers=2, plot=False, progress=False, log=lambda *_: None)
    assert (tmp_path / "killed").exists() and result.worker_deaths == 1
    assert table_bytes(tmp_path / "out") == table_bytes(reference[0])


def test_a_run_whose_worker_keeps_dying_is_a_row_saying_so(tmp_path, monkeypatch):
    monkeypatch.setenv(KILL_ENV, str(tmp_path / "killed"))
    result = run_sweep(spec_of(TINY), tmp_path / "out", workers=1, retries=0, lockstep=1, plot=False,
                       progress=False, log=lambda *_: None)
    failed = [r for r in result.rows if r["status"] == "error"]
    assert len(failed) == 1 and failed[0]["reason"] == "the worker running it died (killed by SIGKILL) 1 times"
    assert result.counts()["ok"] == 11


def test_the_batcher_sizes_tasks_by_measured_time_and_keeps_a_fair_share():
    units = [Unit(i, i, Config().with_seeds((0,)), Change("none", 0), PROTOCOL, (f"k{i}",)) for i in range(100)]
    batcher = Batcher(units, workers=2, seconds=1.0)
    first = batcher.next_task()
    assert len(first) == 1  # nothing measured yet
    batcher.finished(first[0], 0.05)  # 20 runs a second: a task of 1 s is 20 runs
    second = batcher.next_task()
    assert len(second) == 20
    for u in second:
        batcher.finished(u, 0.05)
    sizes = []
    while batcher:
        task = batcher.next_task()
        sizes.append(len(task))
        for u in task:
            batcher.finished(u, 0.05)
    assert sizes[0] == 19 and sizes[-1] == 1  # a fair share: a quarter of what is left (2 workers), 79 / 4
    assert sum(sizes) == 79 and sizes == sorted(sizes, reverse=True)


# --- resume --------------------------------------------------------------------------------------------


def test_a_grown_sweep_runs_only_its_new_runs(reference, tmp_path):
    small = TINY.replace("seeds = 3", "seeds = 2")
    first = run_sweep(spec_of(small), tmp_path, workers=1, plot=False, progress=False, log=lambda *_: None)
    again = run_sweep(spec_of(TINY), tmp_path, workers=1, plot=False, progress=False, log=lambda *_: None)
    assert (first.ran, again.ran, again.reused) == (8, 4, 8)
    assert table_bytes(tmp_path) == table_bytes(reference[0])
    done = run_sweep(spec_of(TINY), tmp_path, workers=1, plot=False, progress=False, log=lambda *_: None)
    assert (done.ran, done.reused) == (0, 12)


def test_resume_after_sigkill_runs_each_missing_run_once_and_gives_the_same_table(reference, tmp_path):
    """A real sweep process killed with SIGKILL once its first results are on disk; the rerun runs
    exactly the runs no part holds, and the table equals the uninterrupted sweep's."""
    path = spec_of(TINY, tmp_path)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "vmc.cli", "sweep", str(path), "--out", str(out), "--workers", "1",
               "--lockstep", "1", "--no-plot", "--quiet"]
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + 120
    while not list((out / "runs").glob("*.parquet")) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    (out / "runs" / "part-0-torn.parquet.tmp").write_bytes(b"PAR1 half a part")  # a write cut short
    (out / "runs" / "part-1-bad.parquet").write_bytes(b"not parquet at all")  # a part a disk garbled
    held = {r["key"] for p in (out / "runs").glob("part-*[0-9].parquet") for r in pq.read_table(p).to_pylist()}
    assert 0 < len(held) < 12
    # the workers died with the sweep: nothing holds the folder's lock
    ResultStore(out).close()
    logged = []
    result = run_sweep(spec_of(TINY), out, workers=1, plot=False, progress=False, log=logged.append)
    assert (result.reused, result.ran) == (len(held), 12 - len(held))
    assert any("part-1-bad.parquet" in line for line in logged) and (out / "runs" / "part-1-bad.bad").exists()
    assert not list((out / "runs").glob("*.tmp"))
    assert table_bytes(out) == table_bytes(reference[0])


def test_a_folder_in_use_is_refused(tmp_path):
    store = ResultStore(tmp_path)
    try:
        with pytest.raises(SweepError, match=f"{tmp_path} is in use by another vmc sweep \\(pid {os.getpid()}\\)"):
            ResultStore(tmp_path)
    finally:
        store.close()


# --- the report ------------------------------------------------------------------------------------------


def test_summary_and_figures(reference, tmp_path):
    result = run_sweep(spec_of(TINY), tmp_path, workers=1, plot=True, progress=False, log=lambda *_: None)
    names = sorted(p.name for p in result.files)
    assert names == sorted(["results.parquet", "summary.md", "fields_error_corr1_final.png",
                            "fields_movements_to_20pct.png",
                            "heatmap_error_corr1_final_schedules_eps_out_initial_schedules_sigma_out_final.png"])
    assert all(p.stat().st_size > 5000 for p in result.files if p.suffix == ".png")
    text = (tmp_path / "summary.md").read_text()
    assert "12 runs (4 points): 12 ok, 0 diverged, 0 failed" in text
    median = np.median([r["error_corr1_final"] for r in result.rows if r["point"] == 0])
    assert f"| 0 | 0.5 | " in text and f"{median:.5f} [" in text


def test_the_command_prints_the_summary_and_what_it_wrote(tmp_path, capsys):
    path = spec_of(TINY, tmp_path)
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--no-plot", "--quiet", "--workers", "2"]) == 0
    out = capsys.readouterr().out
    assert "sweep tiny: 4 point(s) x 3 seed(s) = 12 runs; 0 done before, 12 to run on local with 2 worker(s)" in out
    assert "12 run(s) run now, 0 found done; 12 ok, 0 diverged, 0 failed" in out
    assert f"wrote {tmp_path / 'o' / 'results.parquet'}, {tmp_path / 'o' / 'summary.md'}" in out
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--address", "auto"]) == 2


@pytest.mark.parametrize("name", ["arm3-schedules", "gallery-lattices"])
def test_the_studies_tables_are_their_specs_runs(name):
    """docs/sweeps.md's tables were made by their SPECs as this vmc reads them: the same runs (keys)."""
    from vmc.experiments.sweep_spec import load_spec

    docs = Path(__file__).resolve().parents[1] / "docs" / "sweeps"
    spec = load_spec(docs / f"{name}.toml")
    points = PointResolver(spec).points()
    table = pq.read_table(docs / name / "results.parquet")
    assert table.column("key").to_pylist() == [p.key(s) for p in points for s in spec.seeds]
    assert set(table.column("status").to_pylist()) == {"ok"}
