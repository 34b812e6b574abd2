"""Simulator benchmark: env-steps/s of our single env, batched env (N = 16, 64, 256) and IR-SIM.

    .venv/bin/python benchmarks/bench_sim.py [--seconds 3] [--no-irsim] [--world W] [--out benchmarks/results/sim.json]

Prints the same JSON object as ``expertnav bench sim --json`` and writes it, with the raw counts
of every measurement and a description of the machine, to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from _record import machine, write  # noqa: E402

#: Issue 2's targets on a 2-core laptop CPU: ratio to IR-SIM at least this much.
TARGETS = {"batched_64": 100.0, "single": 20.0}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=3.0, help="time per measurement, s")
    p.add_argument("--no-irsim", action="store_true", help="skip IR-SIM (ratios are then null)")
    p.add_argument("--world", default="training_arena",
                   help="a world name or file, or building_map (a 60 m x 40 m floor as a 0.05 m grid)")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "sim.json"))
    a = p.parse_args(argv)

    from expertnav.bench.sim import run_sim_bench

    details: dict = {}
    res = run_sim_bench(seconds=a.seconds, include_irsim=not a.no_irsim, world=a.world, details=details)
    print(json.dumps(res))

    ratios = res["ratio_to_irsim"]
    record = {
        **res,
        "targets": {k: {"ratio_at_least": v, "met": None if ratios.get(k) is None else ratios[k] >= v}
                    for k, v in TARGETS.items()},
        "details": details,
        "meta": {"world": a.world, "seconds_per_measurement": a.seconds,
                 **machine(("numpy", "numba", "gymnasium", "ir-sim", "shapely"))},
    }
    print(f"wrote {write(record, a.out)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
