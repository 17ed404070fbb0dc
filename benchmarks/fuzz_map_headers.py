"""Every bit of every header of a real map, flipped one at a time: each damaged file must be refused
in one MapFileError line or read back identically (tests/test_fuzz_maps.py samples 400 flips of
the same kind; this is the whole of the describing bytes, a few minutes).

    python benchmarks/fuzz_map_headers.py

Prints how many files were refused, read identically, and anything else (a bug: the first few
are shown). The describing bytes are every member's zip header and .npy header and the zip
directory (tests/test_fuzz_maps.py `_structure`).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_fuzz_maps import _same, _structure  # noqa: E402

from vmc import Config, Learner  # noqa: E402
from vmc.io.maps import MapFileError, read_map, save_learner  # noqa: E402


def main() -> None:
    learner = Learner(Config(lattice_shape=(3, 4, 2), seeds=(5,)))
    learner.step(30)
    folder = Path(tempfile.mkdtemp())
    path = save_learner(learner, folder / "real")
    data, expected = path.read_bytes(), read_map(path)
    damaged = folder / "damaged.npz"
    counts, other = {"refused": 0, "identical": 0, "different": 0, "other": 0}, []
    offsets = sorted(set(_structure(data).tolist()) & set(range(len(data))))
    for offset in offsets:
        for bit in range(8):
            broken = bytearray(data)
            broken[offset] ^= 1 << bit
            damaged.write_bytes(bytes(broken))
            try:
                got = read_map(damaged)
            except MapFileError as exc:
                counts["refused" if "\n" not in str(exc) else "other"] += 1
                continue
            except Exception as exc:  # a bug: the reader let another exception through
                counts["other"] += 1
                other.append(f"byte {offset} bit {bit}: {type(exc).__name__}: {exc}")
                continue
            kind = "identical" if _same(got, expected) else "different"
            counts[kind] += 1
            if kind == "different":
                other.append(f"byte {offset} bit {bit}: read a different map without a word")
    print(f"{len(data)} bytes, {len(offsets)} describing bytes, {8 * len(offsets)} flips: {counts}")
    for line in other[:10]:
        print(line)


if __name__ == "__main__":
    main()
