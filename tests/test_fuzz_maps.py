"""Fuzzing the map reader: seeded bit flips and truncations of a real map.

Each damaged file is either refused with one MapFileError line naming the file, or (a bit the
format does not use, e.g. a zip timestamp) read back identically; never another exception.
"""

from __future__ import annotations

import numpy as np
import pytest

from vmc import Config, Learner
from vmc.io.maps import MapFileError, load_learner, read_map, save_learner

FLIPS, CUTS, FULL_LOADS = 400, 60, 3


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    learner = Learner(Config(lattice_shape=(3, 4, 2), seeds=(5,)))
    learner.step(30)
    path = save_learner(learner, tmp_path_factory.mktemp("fuzz") / "real")
    return learner, path.read_bytes(), read_map(path)


def _same(a, b) -> bool:
    (ha, ua, xa), (hb, ub, xb) = a, b
    return ha == hb and ua == ub and xa.keys() == xb.keys() and all(
        xa[k].dtype == xb[k].dtype and np.array_equal(xa[k], xb[k], equal_nan=xa[k].dtype.kind == "f") for k in xa)


def _structure(data: bytes) -> np.ndarray:
    """Offsets of the bytes that describe rather than hold: every member's zip and .npy headers and
    the zip directory (where a flip once met Python's tokenizer or zipfile's own exceptions)."""
    import io
    import zipfile

    with zipfile.ZipFile(io.BytesIO(data)) as z:
        infos = z.infolist()
        directory = z.start_dir
    spans = [range(i.header_offset, i.header_offset + 30 + len(i.filename) + 128) for i in infos]
    spans.append(range(directory, len(data)))
    return np.concatenate([np.fromiter(s, int) for s in spans])


def _damaged(data: bytes, rng: np.random.Generator):
    structure = _structure(data)
    for i in range(FLIPS):
        broken = bytearray(data)
        # half the flips anywhere, half where the file describes itself
        offset = int(rng.integers(len(data)) if i % 2 else rng.choice(structure))
        broken[offset] ^= 1 << int(rng.integers(8))
        yield f"bit flip at byte {offset}", bytes(broken)
    for i in range(CUTS):
        keep = int(rng.integers(len(data)))
        yield f"cut to {keep} bytes", data[:keep]


def test_damaged_maps_are_refused_in_one_line_or_read_identically(original, tmp_path):
    learner, data, expected = original
    counts = {"refused": 0, "identical": 0}
    full = 0
    path = tmp_path / "damaged.npz"
    for what, damaged in _damaged(data, np.random.default_rng(17)):
        path.write_bytes(damaged)
        try:
            got = read_map(path)
        except MapFileError as exc:
            message = str(exc)
            assert "\n" not in message and str(path) in message and len(message) < 400, (what, message)
            counts["refused"] += 1
            continue
        assert _same(got, expected), f"{what}: read a different map without a word"
        counts["identical"] += 1
        if full < FULL_LOADS:  # the same content gives the same learner (a few checked end to end)
            full += 1
            loaded = load_learner(path)
            for name in ("w", "theta", "A", "metric"):
                assert np.array_equal(getattr(loaded, name), getattr(learner, name)), what
    assert counts["refused"] + counts["identical"] == FLIPS + CUTS
    assert counts["refused"] > FLIPS // 2  # most bytes matter (CRC-checked data)
    print(f"\n{FLIPS} bit flips and {CUTS} truncations: {counts}")
