"""Check: the engine's kernel gives the baseline kernel's numbers bit for bit.

Run: ``.venv/bin/python benchmarks/compare_kernels.py [COMMIT]`` (default: the last
one-robot kernel, ``bench_parallel.BASELINE``). Every scenario below is simulated twice,
serial and ``prange``, once with the kernel at ``COMMIT`` (``git show``) and once with
this one; every stored array and the notes are compared (paper team with fault-tolerant
control, two model groups, estimate feedback with a torque limit, wrapped heading, large
teams with noise, unicycles on the path heading, diverging runs). Prints one line per run
and exits 1 on any difference.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import coopdiag.simulation._kernels as kernels
from coopdiag.simulation import Scenario, simulate, team_scenario
from coopdiag.simulation.engine import EngineOptions

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_parallel import BASELINE, _baseline_kernel

ARRAYS = ("time", "state", "estimate", "reference", "output", "input", "fault",
          "fault_estimate", "residual", "alarm", "fault_alarm", "fix_time", "fix_position",
          "fix_true", "fix_converged", "ranges")


PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "paper.toml"


def uni(**ov: object) -> Scenario:
    """The paper team on unicycles, no fault, 2 s."""
    data = Scenario.from_toml(PAPER).model_dump(mode="python")
    for rc in data["robots"]:
        rc["model"] = "unicycle"
    data["faults"] = []
    return Scenario.from_dict(data).with_overrides({"simulation.duration": 2.0, **ov})


def main() -> int:
    """Compare; 0 when every run is identical, 1 otherwise."""
    commit = sys.argv[1] if len(sys.argv) > 1 else BASELINE
    old = _baseline_kernel(commit)
    if old is None:
        raise SystemExit(f"cannot read the kernel at {commit} (git show failed)")
    new = (kernels.run_steps, kernels.run_steps_parallel)
    bad = 0
    paper = Scenario.paper()
    one = {"simulation.duration": 1.0}
    diverge = {"simulation.duration": 3.0, "diagnosis.threshold": 1.0}
    cases = {
        "paper ftc": paper.with_overrides({"simulation.duration": 1.5, "faults.0.start": 0.5,
                                           "control.fault_tolerant": True}),
        "paper 2 groups": paper.with_overrides({**one, "robots.1.coefficients": "paper"}),
        "paper estimate fb": paper.with_overrides({**one, "control.feedback": "estimate",
                                                   "control.torque_limit": 2.0}),
        "paper wrapped": paper.with_overrides({**one, "control.heading_error": "wrapped",
                                               "control.fault_tolerant": True,
                                               "control.torque_limit": 1.0}),
        "unicycle wrapped": uni(**{"control.heading_error": "wrapped"}),
        "team40": team_scenario(40, duration=0.3, store_every=1, overrides={
            "disturbance.noise_std": 0.3, "communication.latency": 0.02}),
        "team37 2 groups": team_scenario(37, duration=0.3, store_every=1, overrides={
            "robots.5.coefficients": "paper", "robots.20.coefficients": "paper"}),
        "unicycle path": uni(),
        "unicycle diverging": uni(**{"control.heading": "reference",
                                     "simulation.duration": 20.0}),
        "diverge 1e150": paper.with_overrides({**diverge, "faults": [
            {"robot": 0, "actuator": 0, "magnitude": 1e150, "start": 1.0}]}),
        "diverge 1e300": paper.with_overrides({**diverge, "simulation.duration": 2.0,
                                               "faults": [{"robot": 0, "magnitude": 1e300,
                                                           "start": 1.0}]}),
    }
    bad = 0
    for name, scn in cases.items():
        for par in (False, True):
            opts = EngineOptions(parallel=par, parallel_above=1)
            res: dict[str, object] = {}
            for tag, (rs, rp) in (("old", (old.run_steps, old.run_steps_parallel)),
                                  ("new", new)):
                kernels.run_steps, kernels.run_steps_parallel = rs, rp
                try:
                    with np.errstate(all="ignore"):
                        res[tag] = simulate(scn, options=opts)
                except Exception as e:  # reported as a difference
                    res[tag] = e
                finally:
                    kernels.run_steps, kernels.run_steps_parallel = new
            a, b = res["old"], res["new"]
            if isinstance(a, Exception) or isinstance(b, Exception):
                print(f"{name:22s} parallel={par!s:5} raised: {a!r:.200} / {b!r:.200}")
                bad += 1
                continue
            diffs = [n for n in ARRAYS if not np.array_equal(getattr(a, n), getattr(b, n),
                                                             equal_nan=True)]
            same_notes = a.notes == b.notes  # type: ignore[attr-defined]
            print(f"{name:22s} parallel={par!s:5} identical={not diffs and same_notes} "
                  f"arrays that differ: {diffs}, notes equal: {same_notes}")
            bad += bool(diffs or not same_notes)
    print("runs that differ:", bad)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
