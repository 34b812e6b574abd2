"""The buildings suite: a policy on held-out generated floors, success / collision / timeout by
task category (``expertnav evaluate RUN --suite buildings``).

Floor ``i`` of the suite is ``generate_building(EVAL_FLOOR_SEED0 + i)``, a seed that training never
draws (:data:`expertnav.core.buildings.EVAL_FLOOR_SEED0`). On it one task is drawn
(:class:`expertnav.core.buildings.TaskSampler`, the task's own generator seeded by the floor's seed):
a start and a goal 1.5-6 m apart in a straight line that the global planner joins with a path of
at most :data:`MAX_PATH` m, of category ``CATEGORIES[i % 5]`` (so that each category gets a fifth of
the suite); a floor on which no task of that category turns up in the sampler's tries gets a task
of any category, and the category it has is the one counted. The policy drives it from the start
pose to the goal, as every evaluation episode: deterministic, 500 steps at most.

``buildings_planned`` is the same suite driven by the policy under the global plan: the routes'
"policy+planner" controller (:mod:`expertnav.experiments.routes`: the planner's path from start to
goal, the policy handed a waypoint along it in place of the goal, replanning when it strays), on
the same floors, tasks, seeds and 500 steps. The two together tell what the policy does alone and
what it does as the local planner it is on a robot.

Drawing the tasks takes seconds a floor (a narrow gap is rare), so the suite's tasks are bundled,
drawn once by this rule, in ``buildings_suite.json`` beside this module (``python -m
expertnav.experiments.evaluate.buildings`` writes it again); a test draws a sample of them anew
and checks that they agree, so the file cannot drift from the generator. Floors past the file's
are drawn on the fly.

Rates come with Wilson 95% intervals (``scipy.stats.binomtest``), since 40 episodes a category
leave a rate's interval ten points wide or more.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from expertnav.core.buildings import CATEGORIES, EVAL_FLOOR_SEED0, Task, TaskSampler
from expertnav.core.worlds import World, generate_building
from expertnav.experiments.evaluate.common import END_NAMES, PolicyFn, _sim_config, _write_json
from expertnav.experiments.evaluate.rollouts import rollout_fixed

SUITE_SIZE = 200  #: floors in the suite
GOAL_DISTANCE = (1.5, 6.0)  #: m, start to goal in a straight line
MAX_PATH = 15.0  #: m: the longest planned path of a task (reachable well within 500 steps at 0.5 m/s)
SUITES = ("buildings", "buildings_planned")  #: the names `evaluate --suite` takes
SUITE_STEPS = 500  #: steps an episode of the suite may take
SUITE_FILE = Path(__file__).with_name("buildings_suite.json")  #: the bundled tasks of the suite


@dataclasses.dataclass(frozen=True, eq=False)
class SuiteTask:
    """Floor ``index`` of the suite: its seed, the world and the task drawn on it."""

    index: int
    seed: int
    world: World
    task: Task


def suite_task(index: int, seed0: int = EVAL_FLOOR_SEED0) -> SuiteTask:
    """The floor and task ``index`` of the suite (module docstring), the same on every call."""
    seed = int(seed0) + int(index)
    world = generate_building(seed)
    sampler = TaskSampler(world)
    want = CATEGORIES[index % len(CATEGORIES)]
    try:
        task = sampler.sample(np.random.default_rng([seed, 1]), GOAL_DISTANCE, category=want, max_length=MAX_PATH)
    except RuntimeError:  # a floor without such a task: the category it gets is the one counted
        task = sampler.sample(np.random.default_rng([seed, 2]), GOAL_DISTANCE, max_length=MAX_PATH)
    return SuiteTask(index=int(index), seed=seed, world=world, task=task)


def task_record(st: SuiteTask) -> dict:
    """What the bundled file keeps of a suite task (the floor is generated again from its seed)."""
    t = st.task
    return {"floor": st.index, "seed": st.seed, "category": t.category, "tags": sorted(t.tags),
            "start": [round(v, 6) for v in t.start], "goal": [round(v, 6) for v in t.goal],
            "plan_length": round(t.length, 4)}


def suite_records(n: int, seed0: int = EVAL_FLOOR_SEED0, path: Path = SUITE_FILE) -> list[dict]:
    """The first ``n`` task records: from the bundled file where it has them, drawn for the rest."""
    have: list[dict] = []
    if seed0 == EVAL_FLOOR_SEED0 and path.exists():
        have = json.loads(path.read_text())["tasks"][:n]
    return have + [task_record(suite_task(i, seed0)) for i in range(len(have), n)]


def write_suite_file(n: int = SUITE_SIZE, path: Path = SUITE_FILE, progress: bool = True) -> Path:
    """Draw the suite's first ``n`` tasks and write them as the bundled file."""
    from tqdm import tqdm

    tasks = [task_record(suite_task(i)) for i in tqdm(range(n), desc="suite tasks", disable=not progress)]
    doc = {"suite": "buildings", "rule": "expertnav.experiments.evaluate.buildings.suite_task",
           "floor_seed0": EVAL_FLOOR_SEED0, "goal_distance": list(GOAL_DISTANCE), "max_plan_length": MAX_PATH,
           "tasks": tasks}
    path.write_text(json.dumps(doc, indent=1) + "\n")
    return path


def wilson(k: int, n: int) -> tuple[Optional[float], Optional[float]]:
    """The Wilson 95% interval of a rate k / n ((None, None) for n = 0)."""
    if n == 0:
        return None, None
    from scipy.stats import binomtest

    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=0.95, method="wilson")
    return float(ci.low), float(ci.high)


def rates(ends: Sequence[str]) -> dict:
    """episodes, success / collision / timeout fractions and the success rate's 95% interval."""
    ends = list(ends)
    n = len(ends)
    out = {"episodes": n}
    for name in END_NAMES.values():
        out[{"goal": "success"}.get(name, name)] = ends.count(name) / n if n else None
    out["success_ci95"] = list(wilson(ends.count("goal"), n))
    return out


def _drive_alone(policy: PolicyFn, world: World, rec: dict, sim_config) -> tuple[str, int, float, np.ndarray]:
    """The policy given the task's goal: (end, steps, driven length m, poses (T, 2))."""
    r = rollout_fixed(policy, world, [rec["start"]], [rec["goal"]], seeds=[rec["seed"]],
                      sim_config=_sim_config(sim_config))
    return END_NAMES[int(r["end"][0])], int(r["steps"][0]), float(r["path_length"][0]), r["paths"][0]


def _drive_planned(policy: PolicyFn, world: World, rec: dict, sim_config) -> tuple[str, int, float, np.ndarray]:
    """The policy handed waypoints along the global plan (the routes' policy+planner), as :func:`_drive_alone`."""
    from expertnav.core.constants import DT
    from expertnav.experiments.routes import drive_routes, plan_route, policy_controller, world_planner

    w, planner = world_planner(world)
    route = plan_route(planner, rec["start"], rec["goal"])
    (row,) = drive_routes(policy_controller(policy), w, [route], planner=planner, sim_config=_sim_config(sim_config),
                          seed=rec["seed"], record=True, max_steps=SUITE_STEPS)
    return row["end"], int(round(row["time_s"] / DT)), float(row["driven_length"]), row["poses"][:, :2]


def evaluate_buildings(policy: PolicyFn, n: int = SUITE_SIZE, sim_config=None, out_dir: Optional[Path] = None,
                       figure: bool = True, progress: bool = False, seed0: int = EVAL_FLOOR_SEED0,
                       planned: bool = False) -> dict:
    """Run ``policy`` (obs (N, 24) -> actor-space actions (N, 2)) on the first ``n`` floors of the
    suite, given the goal or (``planned``) waypoints along the global plan. Returns (and, with
    ``out_dir``, writes as ``buildings.json``, or ``buildings_planned.json``) the overall rates, the
    rates by category and one record per episode; ``figure`` also draws the PNG of the same name."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"the buildings suite needs a whole number of floors >= 1, got {n!r}")
    from tqdm import tqdm

    name = "buildings_planned" if planned else "buildings"
    drive = _drive_planned if planned else _drive_alone
    episodes, drawn = [], []
    for rec in tqdm(suite_records(n, seed0), desc=f"{name} suite", unit="floor", disable=not progress):
        world = generate_building(rec["seed"])
        end, steps, length, poses = drive(policy, world, rec, sim_config)
        episodes.append({**rec, "end": end, "steps": steps, "path_length": length})
        if figure and len(drawn) < 10 and sum(d[0]["category"] == rec["category"] for d in drawn) < 2:
            drawn.append((rec, world, poses, end))
    out = {"suite": name, "floors": n, "floor_seeds": [int(seed0), int(seed0) + n - 1],
           "goal_distance": list(GOAL_DISTANCE), "max_plan_length": MAX_PATH,
           **rates([e["end"] for e in episodes]),
           "by_category": {c: rates([e["end"] for e in episodes if e["category"] == c]) for c in CATEGORIES},
           "episodes_detail": episodes}
    if out_dir is not None:
        out_dir = Path(out_dir)
        _write_json(out, out_dir / f"{name}.json")
        if figure:
            out["figure"] = str(plot_buildings(drawn, out_dir / f"{name}.png"))
    return out


def plot_buildings(drawn: Sequence[tuple[dict, World, np.ndarray, str]], path: Path) -> Path:
    """Up to two episodes per category: the floor around the task, the plan (dashed grey) and the
    policy's drive (green: goal, red: collision, orange: timeout)."""
    import matplotlib.pyplot as plt

    from expertnav.core.planning import GlobalPlanner
    from expertnav.core.plotting import draw_pose, draw_world
    from expertnav.core.worlds import rasterize

    cols = 5
    rows = max(1, -(-len(drawn) // cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.4 * rows), squeeze=False)
    colors = {"goal": "tab:green", "collision": "tab:red", "timeout": "tab:orange"}
    for ax, (rec, world, poses, end) in zip(axes.ravel(), drawn):
        plan = GlobalPlanner(rasterize(world)).plan(rec["start"][:2], rec["goal"])
        draw_world(ax, world)
        ax.plot(plan[:, 0], plan[:, 1], "--", color="0.5", lw=1)
        ax.plot(poses[:, 0], poses[:, 1], color=colors[end], lw=1.5)
        draw_pose(ax, rec["start"])
        ax.plot(*rec["goal"], "*", color="gold", ms=12, mec="k")
        pts = np.concatenate([plan, poses[:, :2]])
        lo, hi = pts.min(axis=0) - 2.0, pts.max(axis=0) + 2.0
        half = 0.5 * (hi - lo).max()
        mid = 0.5 * (lo + hi)
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
        ax.set_title(f"floor {rec['floor']}: {rec['category']} ({end})", fontsize=9)
    for ax in axes.ravel()[len(drawn):]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def format_buildings(res: dict) -> str:
    """Overall and per-category lines for the printed summary."""
    def line(name: str, r: dict) -> str:
        if not r["episodes"]:
            return f"  {name:16s} no episode"
        lo, hi = r["success_ci95"]
        return (f"  {name:16s}{r['episodes']:4d} episodes: success {r['success']:.0%} [{lo:.0%}, {hi:.0%}], "
                f"collision {r['collision']:.0%}, timeout {r['timeout']:.0%}")

    lines = [f"{res.get('suite', 'buildings')} suite ({res['floors']} held-out floors, seeds {res['floor_seeds'][0]}..{res['floor_seeds'][1]}):",
             line("all", res)]
    lines += [line(c, r) for c, r in res["by_category"].items()]
    return "\n".join(lines)


if __name__ == "__main__":
    print(write_suite_file())
