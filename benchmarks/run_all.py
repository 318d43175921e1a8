"""Run every benchmark in this folder, one after the other (``make bench``).

Each benchmark prints its own table and the ratios it measured in the same run.
``--quick`` passes ``--quick`` to each (smaller sizes, for a smoke run).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> int:
    """Run ``bench_*.py`` in name order; return the number of failures."""
    args = sys.argv[1:] if argv is None else argv
    failures = 0
    for script in sorted(HERE.glob("bench_*.py")):
        print(f"\n=== {script.name} {' '.join(args)}", flush=True)
        rc = subprocess.call([sys.executable, str(script), *args])
        if rc != 0:
            print(f"!!! {script.name} exited with {rc}", flush=True)
            failures += 1
    return failures


if __name__ == "__main__":
    raise SystemExit(main())
