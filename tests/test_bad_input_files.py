"""Files that are not what they seem and outputs that cannot be written: one line, before the work
where it can be known then, nothing half-written after. Rows of docs/bad-input.md."""

from __future__ import annotations

import collections
import os
import shutil
import time

import pytest

from vmc import Config, ConfigError, Learner
from vmc.cli import main
from vmc.io.config_file import load_config
from vmc.io.maps import save_learner

QUICK = ["--steps", "20", "--seeds", "1", "--lattice", "3x4x2", "--eval-every", "10", "--eval-targets", "10",
         "--quiet", "--no-plot"]


def _one_line(argv, capsys) -> tuple[int, str]:
    code = main(argv)
    err = capsys.readouterr().err
    assert err.startswith("vmc: error: ") and err.count("\n") == 1 and "Traceback" not in err, err
    return code, err


# --- configuration files -------------------------------------------------------------------------


def test_a_device_or_fifo_is_not_read_as_a_config(tmp_path):
    with pytest.raises(ConfigError, match="config file /dev/zero is not a regular file"):
        load_config("/dev/zero")
    fifo = tmp_path / "c.toml"
    os.mkfifo(fifo)  # opening it to read would block for ever
    with pytest.raises(ConfigError, match="is not a regular file"):
        load_config(fifo)


def test_a_config_of_megabytes_is_refused_unread(tmp_path):
    big = tmp_path / "big.toml"
    big.write_text("# padding\n" * 200_000)
    with pytest.raises(ConfigError, match=r"big.toml is larger than 1 MiB \(a configuration is kilobytes\)"):
        load_config(big)


@pytest.mark.parametrize("depth", [40, 3000])
def test_deeply_nested_arrays_are_refused(tmp_path, depth):
    deep = tmp_path / "deep.toml"
    deep.write_text("[init]\ntheta_low = " + "[" * depth + "]" * depth + "\n")
    with pytest.raises(ConfigError, match=r"deep.toml: not valid TOML here \(nested deeper than 32\)"):
        load_config(deep)


def test_the_command_line_says_the_same_in_one_line(capsys, tmp_path):
    code, err = _one_line(["curve", "--out", str(tmp_path / "o"), "--config", "/dev/zero"] + QUICK, capsys)
    assert code == 2 and "not a regular file" in err


# --- output folders and files ---------------------------------------------------------------------


def test_an_empty_or_folder_save_final_is_refused_before_learning(capsys, tmp_path):
    for target in ("", str(tmp_path) + os.sep):
        code, err = _one_line(["curve", "--out", str(tmp_path / "o"), "--save-final", target] + QUICK, capsys)
        assert code == 2 and "give a file name" in err
    code, err = _one_line(["curve", "--out", ""] + QUICK, capsys)
    assert code == 2 and "--out '': give a folder" in err


def test_an_output_folder_that_cannot_be_made_is_refused_before_learning(capsys, tmp_path):
    (tmp_path / "afile").write_text("x")
    code, err = _one_line(["curve", "--out", str(tmp_path / "afile")] + QUICK, capsys)
    assert code == 2 and "cannot create output directory" in err


def test_a_full_disk_is_seen_before_learning(capsys, tmp_path, monkeypatch):
    usage = collections.namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda path: usage(10**9, 10**9 - 1000, 1000))
    code, err = _one_line(["curve", "--out", str(tmp_path / "o")] + QUICK, capsys)
    assert code == 2 and "has 1000 B free, 4 MiB are needed" in err
    code, err = _one_line(["curve", "--out", str(tmp_path / "o"), "--save-final", str(tmp_path / "m.npz")] + QUICK,
                          capsys)
    assert code == 2 and "--save-final" in err and "free" in err


def test_a_write_that_fails_after_the_work_leaves_nothing_half_written(capsys, tmp_path, monkeypatch):
    from vmc.experiments.curves import Curve

    def full_disk(self, path):
        with open(path, "w") as f:
            f.write("step,extended")  # half a file, then the disk is full
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Curve, "write_csv", full_disk)
    out = tmp_path / "o"
    code, err = _one_line(["curve", "--out", str(out)] + QUICK, capsys)
    assert code == 1 and f"cannot write {out / 'curve.csv'}: No space left on device" in err
    assert not (out / "curve.csv").exists()


def test_temporaries_of_a_killed_save_are_swept_at_the_next_save(tmp_path):
    learner = Learner(Config(lattice_shape=(3, 4, 2)))
    left = [tmp_path / ".m.npz.abc123.tmp", tmp_path / ".m.npz.def456.tmp"]
    for tmp in left:
        tmp.write_bytes(b"half a map")
        os.utime(tmp, (time.time() - 3600,) * 2)  # a kill -9 an hour ago
    fresh = tmp_path / ".m.npz.ghi789.tmp"
    fresh.write_bytes(b"a save under way elsewhere")
    other = tmp_path / ".other.npz.abc.tmp"
    other.write_bytes(b"another map's")
    os.utime(other, (time.time() - 3600,) * 2)
    save_learner(learner, tmp_path / "m")
    assert sorted(p.name for p in tmp_path.iterdir()) == [".m.npz.ghi789.tmp", ".other.npz.abc.tmp", "m.npz"]


def test_an_origin_at_the_edge_of_floats_is_one_line_without_warnings(capsys, tmp_path):
    # 1e308 in an origin once overflowed the forward kinematics: 5 RuntimeWarning lines, then a wrong reason
    links = "".join(f'<link name="l{i}"/>' for i in range(4))
    joints = "".join(f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
                     f'<origin xyz="{"0 1e308 0.1" if i == 2 else "0 0 0.1"}"/><axis xyz="0 1 0"/>'
                     f'<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>' for i in range(3))
    path = tmp_path / "big.urdf"
    path.write_text(f'<robot name="big">{links}{joints}</robot>')
    code, err = _one_line(["curve", "--out", str(tmp_path / "o"), *QUICK, "--urdf", str(path), "--ee-link", "l3"],
                          capsys)
    assert code == 2 and "joint 'j2' origin xyz in" in err and "must lie within ±1e+06, got '0 1e308 0.1'" in err
