"""Reset cost of a new generated floor per reset (``env.world: generated``).

    .venv/bin/python benchmarks/bench_floors.py [--resets 40] [--size 30 --size 20 ...] [--envs 8]
        [--out benchmarks/results/floors.json]

For each floor size: ``BatchSim`` over ``floors_world(BuildingParams(size=(S, S)))`` with
``--envs`` envs, reset all at once (seeds 0..), then reset one env at a time (as autoreset does)
``--resets`` times. Reported per env reset, process CPU time (steadier than wall time on a shared
machine; wall too): median, 95th percentile and most, and what a step of all envs costs beside it.
A reset draws the floor, rasterizes it, computes its clearance field (the planner's, reused by the
simulator), samples a planner-joined task and writes the grid into the env's slot.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from _record import machine, stats, write  # noqa: E402


def measure(size: float, envs: int, resets: int) -> dict:
    import numpy as np

    from expertnav.core.sim import BatchSim
    from expertnav.core.worlds import BuildingParams, floors_world

    sim = BatchSim(floors_world(BuildingParams(size=(size, size))), envs)
    sim.reset(seeds=range(envs))  # compiles the kernels, draws the first floors
    cpu, wall = [], []
    for i in range(resets):
        mask = np.zeros(envs, dtype=bool)
        mask[i % envs] = True
        t0, w0 = time.process_time(), time.perf_counter()
        sim.reset(mask=mask)
        cpu.append(time.process_time() - t0)
        wall.append(time.perf_counter() - w0)
    vw = np.tile([[0.5, 0.2]], (envs, 1))
    t0 = time.process_time()
    n = 0
    while time.process_time() - t0 < 1.0:  # no resets (they are measured above): envs that ended step on
        sim.step(vw)
        n += 1
    step = (time.process_time() - t0) / n
    rows, cols = sim.grids.maps.clearance.shape[1:]
    return {"size_m": size, "grid_cells": [int(rows), int(cols)], "envs": envs, "resets": resets,
            "reset_cpu_s": stats(cpu), "reset_wall_s": stats(wall), "step_cpu_s_all_envs": step,
            "stack_mb": (sim.grids.maps.blocked.nbytes + sim.grids.maps.clearance.nbytes) / 1e6}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--resets", type=int, default=40)
    p.add_argument("--size", type=float, action="append", help="floor side, m (default: 30 and 20)")
    p.add_argument("--envs", type=int, default=8)
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "floors.json"))
    a = p.parse_args(argv)
    rows = [measure(s, a.envs, a.resets) for s in (a.size or [30.0, 20.0])]
    print(json.dumps(rows))
    print(f"wrote {write({'floors': rows, 'meta': machine()}, a.out)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
