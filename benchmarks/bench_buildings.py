"""Generated buildings at scale: generation time, the free-space check on many floors, and the
categories of many sampled tasks; optionally the figure of docs/worlds.md.

    .venv/bin/python benchmarks/bench_buildings.py [--floors 1000] [--task-floors 50] [--tasks-per-floor 10]
        [--size 30] [--out benchmarks/results/buildings.json] [--png docs/img/generated_buildings.png]

For each of ``--floors`` seeds (0, 1, ...): the time of ``generate_building`` (wall and process
CPU time: median, 95th percentile and most over the floors, one process, after a warm-up; on a
shared machine the CPU time is the steadier figure), the rooms the generator's own check had
to take furniture out of (``repaired``), and an independent check on the grid the planner sees:
``free_components`` (rasterize at 5 cm + clearance field) for a robot of radius 0.25 m + 0.1 m
margin is one piece. Then ``--tasks-per-floor`` tasks on each of the first ``--task-floors``
floors (``TaskSampler``, rng seeded by the floor's seed): their categories and tags, path lengths,
the pairs the planner could not join, and the CPU time of a sampler's set-up and of a task.
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from _record import machine, stats, write  # noqa: E402


def figure(out: Path, seeds=(0, 1, 2, 3), size: float = 30.0) -> Path:
    """Four generated floors, each with a sampled task of each category it has, drawn in the category's colour."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    from expertnav.core.buildings import CATEGORIES, TaskSampler
    from expertnav.core.plotting import draw_world
    from expertnav.core.worlds import generate_building

    colours = dict(zip(CATEGORIES, ("tab:red", "tab:purple", "tab:orange", "tab:green", "tab:blue")))
    fig = Figure(figsize=(12.0, 12.4))
    FigureCanvasAgg(fig)
    labelled: set[str] = set()
    for k, seed in enumerate(seeds):
        ax = fig.add_subplot(2, 2, k + 1)
        world = generate_building(seed, size=(size, size))
        draw_world(ax, world)
        for x0, y0, x1, y1 in world.building.corridors:
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color="tab:blue", alpha=0.08, lw=0, zorder=0))
        sampler, rng = TaskSampler(world), np.random.default_rng(seed)
        for category in CATEGORIES:
            try:
                task = sampler.sample(rng, category=category, max_tries=300)
            except RuntimeError:  # a floor without, e.g., a corridor corner in reach of 6 m
                continue
            ax.plot(task.path[:, 0], task.path[:, 1], color=colours[category], lw=1.6, zorder=6,
                    label=None if category in labelled else category)
            labelled.add(category)
            ax.plot(*task.start[:2], "o", color=colours[category], ms=4, zorder=7)
            ax.plot(*task.goal, "*", color=colours[category], ms=9, zorder=7)
        ax.set_title(f"generate_building({seed}): {len(world.building.rooms)} rooms, "
                     f"{len(world.building.corridors)} corridors, {len(world.building.doors)} doors", fontsize=10)
    fig.legend(loc="lower center", ncol=5, fontsize=10, title="a sampled task of each category (o start, * goal)")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--floors", type=int, default=1000)
    p.add_argument("--task-floors", type=int, default=50)
    p.add_argument("--tasks-per-floor", type=int, default=10)
    p.add_argument("--size", type=float, default=30.0, help="floor side, m")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "buildings.json"))
    p.add_argument("--png", default=None, help="also draw the figure of docs/worlds.md here")
    a = p.parse_args(argv)

    import numpy as np

    from expertnav.core.buildings import CATEGORIES, TaskSampler
    from expertnav.core.constants import ROBOT_RADIUS
    from expertnav.core.worlds import CHECK_MARGIN, BuildingParams, draw_floor, free_components, generate_building

    params = BuildingParams(size=(a.size, a.size))
    generate_building(0, params)  # warm-up: imports, first allocations
    gen_s, gen_cpu, repaired, pieces, obstacles = [], [], [], {}, []
    for seed in range(a.floors):
        t, c = time.perf_counter(), time.process_time()
        world = generate_building(seed, params)
        gen_s.append(time.perf_counter() - t)
        gen_cpu.append(time.process_time() - c)
        obstacles.append(len(world.obstacles))
        if draw_floor(seed, params).repaired:
            repaired.append(seed)
        n = free_components(world.size, world.obstacles, ROBOT_RADIUS + CHECK_MARGIN)[1]
        if n != 1:
            pieces[seed] = n
        if (seed + 1) % 100 == 0:
            print(f"{seed + 1} floors checked", file=sys.stderr)

    cats, tags, lengths, detours = collections.Counter(), collections.Counter(), [], []
    init_s, task_s, unplannable = [], [], 0
    for seed in range(a.task_floors):
        world = generate_building(seed, params)
        c = time.process_time()
        sampler = TaskSampler(world)
        init_s.append(time.process_time() - c)
        rng = np.random.default_rng(seed)
        for _ in range(a.tasks_per_floor):
            c = time.process_time()
            task = sampler.sample(rng)
            task_s.append(time.process_time() - c)
            cats[task.category] += 1
            tags.update(task.tags)
            lengths.append(task.length)
            detours.append(task.length / float(np.hypot(task.goal[0] - task.start[0], task.goal[1] - task.start[1])))
        unplannable += sampler.unplannable
    n_tasks = len(task_s)

    res = {
        "floors": a.floors,
        "generate_ms": {k: 1000 * v for k, v in stats(gen_s).items()},
        "generate_cpu_ms": {k: 1000 * v for k, v in stats(gen_cpu).items()},
        "obstacles_per_floor": stats(obstacles),
        "repaired_floors": repaired,
        "floors_not_one_piece": pieces,
        "tasks": n_tasks,
        "categories": {c: cats[c] for c in CATEGORIES},
        "tags": {c: tags[c] for c in CATEGORIES},
        "path_length_m": stats(lengths),
        "path_over_straight": stats(detours),
        "unplannable_pairs": unplannable,
        "sampler_setup_cpu_ms": {k: 1000 * v for k, v in stats(init_s).items()},
        "task_cpu_ms": {k: 1000 * v for k, v in stats(task_s).items()},
    }
    print(json.dumps(res))
    write({**res, "meta": {"size_m": [a.size, a.size], "task_floors": a.task_floors,
                           "tasks_per_floor": a.tasks_per_floor, **machine()}}, a.out)
    if a.png:
        print(figure(Path(a.png), size=a.size), file=sys.stderr)
    return 0 if not pieces else 1


if __name__ == "__main__":
    sys.exit(main())
