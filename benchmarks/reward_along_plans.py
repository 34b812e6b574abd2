"""What the expert-feature reward (eqs 10-14) pays along the global plan of the buildings suite's tasks.

    .venv/bin/python benchmarks/reward_along_plans.py [--floors 200] [--coefficients FILE] [--shift 0]
        [--out benchmarks/results/reward_along_plans.json]

For each task of the suite (``expertnav evaluate --suite buildings``): poses every 0.25 m along the
planner's path from start to goal (the routes' planner), each heading along the path (at the
point 1 m ahead), and their observations (no lidar noise). At each pose three commands are
rewarded (eq 18's immediate reward, the run's coefficients, default Table 3):

- *follow*: straight on along the plan at 0.6 m/s, the way a path tracker drives it;
- *to goal*: turning in place toward the goal, w = clip(2 theta, -1, 1);
- *stand*: (0, 0).

Reported per task category: the share of poses where following the plan earns less than turning
to the goal, and less than standing; the mean rewards; and |theta| (the goal's bearing off the
plan's heading). Where the way to the goal leaves the goal's direction (corners, gaps, doors),
eqs 12-13, which expect the expert to slow down and turn toward the goal, pay for not following
the way.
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

SPACING = 0.25  #: m between poses along a plan
AHEAD = 1.0  #: m: the heading points at the plan this far ahead
FOLLOW_V = 0.6  #: m/s of the follow command


def along_plan(rec: dict, reward) -> dict:
    """Rewards of the three commands at poses along one suite task's plan: arrays (K,) and |theta| (K,)."""
    import numpy as np

    from expertnav.core.config import SimConfig
    from expertnav.core.paths import arc_lengths, point_at
    from expertnav.core.sim import BatchSim
    from expertnav.core.worlds import generate_building
    from expertnav.experiments.routes import plan_route, world_planner

    world, planner = world_planner(generate_building(rec["seed"]))
    path = plan_route(planner, rec["start"], rec["goal"]).path
    length = arc_lengths(path)[-1]
    s = np.arange(0.0, max(length - 0.5, 0.01), SPACING)  # the last 0.5 m faces the goal anyway
    pts = np.array([point_at(path, x) for x in s])
    ahead = np.array([point_at(path, min(x + AHEAD, length)) for x in s])
    yaw = np.arctan2(ahead[:, 1] - pts[:, 1], ahead[:, 0] - pts[:, 0])
    k = len(pts)
    sim = BatchSim(world, k, SimConfig(lidar_noise=0.0))
    obs = sim.reset(start=np.c_[pts, yaw], goal=np.tile(np.asarray(rec["goal"])[:2], (k, 1))).copy()
    theta, no = obs[:, 21], np.zeros(k, dtype=bool)
    commands = {"follow": np.c_[np.full(k, FOLLOW_V), np.zeros(k)],
                "to_goal": np.c_[np.zeros(k), np.clip(2.0 * theta, -1.0, 1.0)], "stand": np.zeros((k, 2))}
    return {**{c: reward(obs, vw, obs, no, no) for c, vw in commands.items()}, "abs_theta": np.abs(theta)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--floors", type=int, default=200, help="suite tasks (floors) to measure")
    p.add_argument("--coefficients", default=None, help="coefficients.yaml of `expertnav fit` (default: Table 3)")
    p.add_argument("--shift", type=float, default=0.0, help="reward.shift (0: the paper's reward)")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "reward_along_plans.json"))
    a = p.parse_args(argv)
    import numpy as np

    from expertnav.experiments.evaluate.buildings import suite_records
    from expertnav.method.features import load_coefficients
    from expertnav.method.rewards import make_reward

    coeffs = load_coefficients(a.coefficients) if a.coefficients else None
    reward = make_reward("expert", coeffs, shift=a.shift)
    per: dict[str, list[dict]] = {}
    for rec in suite_records(a.floors):
        per.setdefault(rec["category"], []).append(along_plan(rec, reward))
    res = {}
    for cat, rows in per.items():
        r = {k: np.concatenate([x[k] for x in rows]) for k in rows[0]}
        res[cat] = {"tasks": len(rows), "poses": int(r["follow"].size),
                    "share_follow_below_to_goal": float(np.mean(r["follow"] < r["to_goal"])),
                    "share_follow_below_stand": float(np.mean(r["follow"] < r["stand"])),
                    **{f"mean_r_{c}": float(r[c].mean()) for c in ("follow", "to_goal", "stand")},
                    "median_abs_theta": float(np.median(r["abs_theta"])),
                    "share_abs_theta_over_90deg": float(np.mean(r["abs_theta"] > np.pi / 2))}
    print(json.dumps(res, indent=1))
    meta = {"floors": a.floors, "coefficients": a.coefficients or "Table 3", "shift": a.shift, **machine()}
    print(f"wrote {write({'categories': res, 'meta': meta}, a.out)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
