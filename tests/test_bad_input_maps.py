"""Hostile and damaged map files, crafted one by one: each is one MapFileError line naming the file
(exit 2 from `vmc reach`), refused before anything big is allocated. The rows of docs/bad-input.md."""

from __future__ import annotations

import io
import json
import os
import struct
import warnings
import zipfile

import numpy as np
import pytest

from vmc import Config, InitConfig, Learner
from vmc.cli import main
from vmc.io.maps import MapFileError, load_learner, map_networks, save_learner


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    learner = Learner(Config(lattice_shape=(3, 4, 2)))
    learner.step(10)
    return save_learner(learner, tmp_path_factory.mktemp("maps") / "good")


def _members(path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as z:
        return {name: z.read(name) for name in z.namelist()}


def _write(path, members, compression=zipfile.ZIP_STORED):
    with zipfile.ZipFile(path, "w", compression) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return path


def _npy(array) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()


def _refused(path, *fragments) -> str:
    with pytest.raises(MapFileError) as info:
        load_learner(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message and len(message) < 300, message
    for fragment in fragments:
        assert fragment in message, message
    return message


def _header_of(good) -> dict:
    return json.loads(str(np.load(io.BytesIO(_members(good)["header.npy"]))))


def test_a_header_nested_100000_deep_is_refused_before_parsing(good, tmp_path):
    members = _members(good)
    members["header.npy"] = _npy(np.array("[" * 100_000 + "]" * 100_000))
    _refused(_write(tmp_path / "deep.npz", members), "its header nests 100000 deep; at most 32")


def test_a_huge_header_is_refused_from_its_declared_size(good, tmp_path):
    header = _header_of(good)
    header["urdf_source"] = "x" * 5_000_000
    members = _members(good)
    members["header.npy"] = _npy(np.array(json.dumps(header)))
    _refused(_write(tmp_path / "big.npz", members), "its header is", "characters long")


def test_a_damaged_npy_header_is_not_evaluated(good, tmp_path):
    members = _members(good)
    data = bytearray(members["state/A.npy"])
    data[data.index(b"(")] = ord("[")  # what once reached Python's tokenizer (TokenError)
    members["state/A.npy"] = bytes(data)
    _refused(_write(tmp_path / "npy.npz", members), "member 'state/A.npy' has a malformed .npy header")
    objects = b"{'descr': '|O', 'fortran_order': False, 'shape': (1,), }\n"  # pickled objects: never
    members["state/A.npy"] = b"\x93NUMPY\x01\x00" + struct.pack("<H", len(objects)) + objects + bytes(8)
    _refused(_write(tmp_path / "obj.npz", members), "malformed .npy header")


def test_a_declared_shape_of_a_trillion_numbers_is_refused_without_allocating(good, tmp_path):
    members = _members(good)
    head = members["state/w.npy"]
    text = head[10:10 + struct.unpack("<H", head[8:10])[0]].decode("latin1")
    big = text.replace("(1, 24, 4)", "(1000000000000, 4)")
    members["state/w.npy"] = head[:8] + struct.pack("<H", len(big)) + big.encode("latin1") + head[10 + len(text):]
    _refused(_write(tmp_path / "shape.npz", members), "declares shape [1000000000000, 4] of float64, 29.1 TiB")


def test_a_wrong_but_consistent_shape_is_refused_before_reading(good, tmp_path):
    members = _members(good)
    members["state/A.npy"] = _npy(np.zeros((1, 24, 3, 5)))
    _refused(_write(tmp_path / "a.npz", members), "A is float64[1, 24, 3, 5], expected [1, 24, 3, 4]")


def test_a_zip_bomb_is_refused_from_its_directory(good, tmp_path):
    members = _members(good)
    members["state/bomb.npy"] = b"\x93NUMPY\x01\x00" + struct.pack("<H", 118) + \
        b"{'descr': '|u1', 'fortran_order': False, 'shape': (50000000,), }".ljust(117) + b"\n" + bytes(50_000_000)
    bomb = _write(tmp_path / "bomb.npz", members, zipfile.ZIP_DEFLATED)
    assert bomb.stat().st_size < 1_000_000
    _refused(bomb, "would unpack to", "at most")


def test_an_encrypted_or_foreign_compressed_member_is_refused(good, tmp_path):
    data = bytearray(good.read_bytes())
    with zipfile.ZipFile(good) as z:
        directory = z.start_dir
    flags = data.index(b"PK\x01\x02", directory) + 8  # the first directory entry's flag bits
    encrypted = bytearray(data)
    encrypted[flags] |= 1
    (tmp_path / "enc.npz").write_bytes(bytes(encrypted))
    _refused(tmp_path / "enc.npz", "is encrypted")
    method = bytearray(data)
    method[flags + 2] = 99  # an unknown compression method (zipfile: NotImplementedError)
    (tmp_path / "method.npz").write_bytes(bytes(method))
    _refused(tmp_path / "method.npz", "compression method 99")


def test_a_member_of_another_name_is_refused(good, tmp_path):
    members = _members(good)
    members["../../etc/passwd"] = b"x"
    _refused(_write(tmp_path / "name.npz", members), "it holds a member '../../etc/passwd'")


@pytest.mark.parametrize("value", ["NaN", "Infinity"])
def test_non_numbers_in_the_header_are_refused(good, tmp_path, value):
    text = json.dumps(_header_of(good)).replace('"t": 10', f'"t": {value}')
    members = _members(good)
    members["header.npy"] = _npy(np.array(text))
    _refused(_write(tmp_path / "nan.npz", members), "header is not valid JSON")


def test_devices_and_fifos_are_not_read(tmp_path):
    _refused("/dev/zero", "not a regular file")
    fifo = tmp_path / "fifo.npz"
    os.mkfifo(fifo)
    _refused(fifo, "not a regular file")
    with pytest.raises(MapFileError, match="not a regular file"):
        map_networks(fifo)


def test_the_command_line_says_one_line_and_exits_2(good, tmp_path, capsys):
    members = _members(good)
    members["header.npy"] = _npy(np.array("{" * 50_000))
    path = _write(tmp_path / "deep.npz", members)
    assert main(["reach", "--map", str(path), "0.3", "0.1", "0.1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"vmc: error: {path}") and err.count("\n") == 1


def test_an_arm_extension_beyond_any_arm_is_refused(good, tmp_path):
    header = _header_of(good)
    header["extension"] = 1e200  # once saved by `--extension 1e200`: every page of the app went blank
    members = _members(good)
    members["header.npy"] = _npy(np.array(json.dumps(header)))
    _refused(_write(tmp_path / "long.npz", members), "arm extension 1e+200")


def test_an_npy_type_numpy_does_not_have_is_refused(good, tmp_path):
    members = _members(good)
    members["state/w.npy"] = members["state/w.npy"].replace(b"'<f8'", b"'<u3'", 1)  # once a TypeError
    _refused(_write(tmp_path / "u3.npz", members), "member 'state/w.npy' has a malformed .npy header")


def _with_state(good, tmp_path, name, **arrays):
    members = _members(good)
    for key, change in arrays.items():
        value = np.load(io.BytesIO(members[f"state/{key}.npy"]))
        members[f"state/{key}.npy"] = _npy(change(value))
    return _write(tmp_path / name, members)


def test_a_map_of_huge_numbers_is_refused_not_reached_with(good, tmp_path, capsys):
    """w, θ and A all 1e200 (once `vmc reach` printed θ = (-inf, -inf, -inf), error nan and three
    RuntimeWarnings, status 0): values no learner has, refused in one line like NaN."""
    huge = _with_state(good, tmp_path, "huge.npz", **{k: lambda v: np.full_like(v, 1e200) for k in ("w", "theta", "A")})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning on the way
        code = main(["reach", "--map", str(huge), "0.3", "0.1", "0.1"])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and err == (
        f"vmc: error: {huge} is corrupted (w holds 1e+200; a learner's stays within ±1.02e+05, "
        "1e+06 times the work space's image)\n"), err


@pytest.mark.parametrize("name, change, fragment", [
    ("theta", lambda v: v + 2e6, "theta holds 2e+06; a learner's stays within ±1e+06, the learner's guard"),
    ("A", lambda v: v * 0 + 5e9, "A holds 5e+09; a learner's stays within ±1e+09, the learner's guard and its init"),
    ("w", lambda v: v * 1e7, "w holds"),
    ("metric", lambda v: -v, "a camera's weight is > 0"),
    ("metric", lambda v: v * 1e101, "a learner's stays within ±1e+100, a camera's weight"),
])
def test_values_beyond_any_learner_s_are_refused(good, tmp_path, name, change, fragment):
    _refused(_with_state(good, tmp_path, f"{name}.npz", **{name: change}), "is corrupted (", fragment)


def test_what_a_learner_may_have_still_loads(tmp_path):
    """A learner before its first step holds its init's A (an --a-range of 1e12 is allowed, and
    diverges at once); a diverged network's frozen state is not checked: both load."""
    learner = Learner(Config(lattice_shape=(3, 4, 2), seeds=(0, 1), init=InitConfig(a_range=1e12)))
    loaded = load_learner(save_learner(learner, tmp_path / "wide"))
    assert np.array_equal(loaded.A, learner.A) and np.abs(loaded.A).max() > 1e9
    learner.step(1)
    assert learner.diverged.all()
    learner.A[0] = 1e200  # (a diverged network's state is evidence, not used)
    assert load_learner(save_learner(learner, tmp_path / "diverged", allow_diverged=True)).diverged.all()
