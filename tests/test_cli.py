"""The `vmc` command line: parsing, one-line errors, a tiny curve, fast start-up, the quick bench."""

import csv
import subprocess
import sys

import pytest

from vmc.cli import main

TINY = ["curve", "--seeds", "2", "--steps", "300", "--extend-at", "200", "--eval-every", "100",
        "--eval-targets", "100", "--no-plot", "--quiet"]


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("argv", [
    ["curve", "--out", "X", "--steps", "-1"],
    ["curve", "--out", "X", "--steps", "ten"],
    ["curve", "--out", "X", "--lattice", "7x12"],
    ["curve", "--out", "X", "--lattice", "7x0x4"],
    ["curve", "--out", "X", "--init", "random"],
    ["curve", "--out", "X", "--eps-initial", "nan"],
    ["curve", "--out", "X", "--arm", "no_such_arm"],
    ["curve", "--out", "X", "--sigma-out-initial", "0"],        # ConfigError: σ' 0 -> 0.05
    ["curve", "--out", "X", "--eps-initial", "2"],              # ConfigError: a step size > 1
    ["curve", "--out", "X", "--sigma-initial", "-1"],           # ConfigError: negative σ
    ["curve", "--out", "X", "--steps", "300", "--extend-at", "500"],
    ["curve", "--out", "X", "--ee-link", "no_such_link"],       # RobotModelError
    ["curve"],                                                  # --out is required
    ["figures", "--out", "X", "--steps", "2000,0"],
    ["frobnicate"],
])
def test_bad_values_give_one_line_and_exit_2(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(argv, capsys)
    assert code == 2
    assert err.startswith("vmc: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err


def test_malformed_urdf_is_one_line(capsys, tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot")
    code, out, err = run(["curve", "--out", str(tmp_path), "--arm", str(bad)], capsys)
    assert code == 2 and err.startswith("vmc: error: ") and err.count("\n") == 1


def test_tiny_curve_writes_the_csv(tmp_path, capsys):
    code, out, err = run(TINY + ["--out", str(tmp_path)], capsys)
    assert code == 0
    assert not (tmp_path / "curve.png").exists()
    with open(tmp_path / "curve.csv", newline="") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
    assert reader.fieldnames == ["step", "seed", "extended", "error_gross", "error_corr1", "error_corr2"]
    keys = [(int(r["step"]), int(r["seed"]), int(r["extended"])) for r in rows]
    assert keys == [(0, 0, 0), (0, 1, 0), (100, 0, 0), (100, 1, 0), (200, 0, 0), (200, 1, 0),
                    (200, 0, 1), (200, 1, 1), (300, 0, 1), (300, 1, 1)]
    assert all(float(r[c]) > 0 for r in rows for c in ("error_gross", "error_corr1", "error_corr2"))
    assert "200 before ext." in out and "200 after ext." in out and "300 (final)" in out


def test_curve_without_extension_and_with_plot(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    argv = ["curve", "--seeds", "1", "--seed-base", "3", "--steps", "100", "--no-extend", "--eval-every", "50",
            "--eval-targets", "20", "--lattice", "3x4x2", "--sigma-out-initial", "0", "--sigma-out-final", "0",
            "--out", str(tmp_path / "new"), "--quiet"]
    code, out, err = run(argv, capsys)
    assert code == 0
    rows = list(csv.DictReader(open(tmp_path / "new" / "curve.csv")))
    assert [(r["step"], r["seed"], r["extended"]) for r in rows] == [("0", "3", "0"), ("50", "3", "0"),
                                                                     ("100", "3", "0")]
    assert (tmp_path / "new" / "curve.png").read_bytes()[:4] == b"\x89PNG"


def test_figures_command(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    code, out, err = run(["figures", "--out", str(tmp_path), "--steps", "0,10", "--lattice", "3x4x2", "--quiet"],
                         capsys)
    assert code == 0
    for name in ("fig11_4.png", "fig11_5.png", "fig11_6.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("argv", [["--help"], ["curve", "--help"], ["figures", "--help"]])
def test_help_imports_neither_viser_nor_matplotlib(argv):
    result = subprocess.run([sys.executable, "-X", "importtime", "-c",
                             "import sys; from vmc.cli import main; sys.exit(main(sys.argv[1:]))", *argv],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0
    assert "usage: vmc" in result.stdout
    imported = {line.split("|")[-1].strip().split(".")[0] for line in result.stderr.splitlines()
                if line.startswith("import time:")}
    assert "vmc" in imported
    assert not imported & {"viser", "matplotlib", "yourdfpy", "trimesh"}


def test_bench_quick(capsys, monkeypatch):
    monkeypatch.setenv("VMC_THREADS", "2")  # the rows in threads, whatever this machine has
    code, out, err = run(["bench", "--quick"], capsys)
    assert code == 0
    for text in ("steps/s", "µs per step", "plain NumPy reference", "evaluation", "full curve",
                 "8 networks, 2 threads, wall (s)", "learning step, 8 networks, 2 threads, wall (µs)"):
        assert text in out
    assert "one thread, one BLAS thread" in out
