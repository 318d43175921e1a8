"""Benchmark: the first touch of a large array, numpy's (huge pages) against base pages.

Run: ``.venv/bin/python benchmarks/bench_pages.py [--mb 300] [--rounds 4]``

Each round starts two fresh processes, one after the other (alternating which goes first),
that allocate ``--mb`` MB of float64 and set it to NaN once (the first touch: the page
faults) and once more (the memory already mapped): ``np.empty`` (numpy's allocator, which
asks for transparent huge pages on arrays of 4 MiB or more) and
``coopdiag.simulation._pages.empty`` (base pages). Printed: MB/s of each fill, each round,
then the median per kind and the ratio base / numpy of the first touch. The figures
depend on the machine and its memory's history (a virtual machine backs its memory
lazily): compare the kinds of one run.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

CHILD = r"""
import json, sys, time
import numpy as np
from coopdiag.simulation import _pages
mb, kind = int(sys.argv[1]), sys.argv[2]
n = mb * 2**20 // 8
t0 = time.perf_counter()
a = np.empty(n) if kind == "numpy" else _pages.empty(n)
a.fill(np.nan)
t1 = time.perf_counter()
a.fill(0.0)
t2 = time.perf_counter()
print(json.dumps({"first": mb / (t1 - t0), "again": mb / (t2 - t1)}))
"""

KINDS = ("numpy", "base pages")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mb", type=int, default=300)
    ap.add_argument("--rounds", type=int, default=4)
    args = ap.parse_args()
    got: dict[str, list[dict[str, float]]] = {k: [] for k in KINDS}
    for rnd in range(args.rounds):
        order = KINDS if rnd % 2 == 0 else KINDS[::-1]
        line = []
        for kind in order:
            out = subprocess.run([sys.executable, "-c", CHILD, str(args.mb), kind.split()[0]],
                                 check=True, capture_output=True, text=True).stdout
            r = json.loads(out)
            got[kind].append(r)
            line.append(f"{kind}: first touch {r['first']:.0f} MB/s, again {r['again']:.0f} MB/s")
        print(f"round {rnd + 1}: " + "; ".join(line))
    med = {k: statistics.median(r["first"] for r in v) for k, v in got.items()}
    print(f"\n{args.mb} MB, median of {args.rounds} rounds, first touch: numpy "
          f"{med['numpy']:.0f} MB/s, base pages {med['base pages']:.0f} MB/s; ratio base / "
          f"numpy {med['base pages'] / med['numpy']:.1f}x")


if __name__ == "__main__":
    main()
