"""Per seed, the error after one correction a given number of steps after the change, against the
error just before it, read from a `vmc compare ... --change extend` CSV (issue 15's moonshot: within
1.5x 100 movements after the extension).

    python benchmarks/rapid_recovery.py docs/curves/rapid/compare.csv [--after 100,300] [--variant NAME]
"""
from __future__ import annotations

import argparse
import csv
import sys
from collections import defaultdict

import numpy as np


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("csv")
    p.add_argument("--after", default="100,300")
    p.add_argument("--variant", help="only this variant (default: every one in the file)")
    a = p.parse_args(argv)
    rows = defaultdict(dict)  # (variant, seed) -> {(step, changed): error after one correction}
    with open(a.csv) as f:
        for r in csv.DictReader(f):
            rows[(r["variant"], int(r["seed"]))][(int(r["step"]), int(r["changed"]))] = float(r["error_corr1"])
    variants = sorted({v for v, _ in rows} if a.variant is None else {a.variant})
    after = [int(x) for x in a.after.split(",")]
    for variant in variants:
        seeds = sorted(s for v, s in rows if v == variant)
        at = min(step for s in seeds for (step, changed) in rows[(variant, s)] if changed)  # the change's step
        before = np.array([rows[(variant, s)][(at, 0)] for s in seeds])
        print(f"{variant}: change at {at}, error before: median {np.median(before):.5f}")
        for d in after:
            e = np.array([rows[(variant, s)].get((at + d, 1), np.nan) for s in seeds])
            ratio = e / before
            print(f"  +{d}: median {np.median(e):.5f} ({np.median(e) / np.median(before):.2f}x the median before); "
                  f"per seed {', '.join(f'{x:.2f}x' for x in ratio)}; within 1.5x: {int(np.sum(ratio <= 1.5))}/{len(seeds)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
