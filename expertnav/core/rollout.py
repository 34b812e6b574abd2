"""Deterministic rollouts of a policy on fixed start/goal pairs (learning curves, baselines)."""

from __future__ import annotations

from typing import Callable, Optional

import numpy as np

from expertnav.core.config import SimConfig
from expertnav.core.constants import action_to_command
from expertnav.core.sim import BatchSim
from expertnav.core.worlds import World

PolicyFn = Callable[[np.ndarray], np.ndarray]  #: obs (N, 24) -> actor-space actions (N, 2)


def rollout_pairs(policy: PolicyFn, world: World | str = "training_arena", episodes: int = 100, seed: int = 12345,
                  goal_distance: Optional[tuple[float, float]] = (1.5, 6.0), sim_config: Optional[SimConfig] = None,
                  record: bool = False) -> dict:
    """Run ``policy`` once from each of ``episodes`` fixed pairs (env i seeded ``seed + i``), all
    in one batch, until goal, collision or the step limit. Returns rates, mean steps, mean path
    length (m) and, with ``record``, each episode's poses."""
    sim = BatchSim(world, episodes, sim_config or SimConfig(), goal_distance=goal_distance)
    obs = sim.reset(seeds=[seed + i for i in range(episodes)]).copy()
    active = np.ones(episodes, dtype=bool)
    end = np.zeros(episodes, dtype=np.int64)  # 1 goal, 2 collision, 3 timeout
    steps = np.zeros(episodes, dtype=np.int64)
    length = np.zeros(episodes)
    paths = [[sim.pose[i].copy()] for i in range(episodes)] if record else None
    starts, goals = sim.pose.copy(), sim.goal.copy()
    layouts = [sim.layout(i) for i in range(episodes)]
    while active.any():
        a = np.asarray(policy(obs), dtype=np.float64)
        prev = sim.pose[:, :2].copy()
        res = sim.step(action_to_command(np.clip(a, -1, 1)))
        length[active] += np.hypot(*(res.pose[active, :2] - prev[active]).T)
        steps[active] += 1
        if record:
            for i in np.flatnonzero(active):
                paths[i].append(res.pose[i].copy())
        code = np.select([res.goal, res.collision, res.truncated], [1, 2, 3], 0)
        finished = active & (code > 0)
        end[finished] = code[finished]
        active &= ~finished
        obs = res.obs
    out = {
        "episodes": episodes,
        "success": float((end == 1).mean()),
        "collision": float((end == 2).mean()),
        "timeout": float((end == 3).mean()),
        "mean_steps": float(steps.mean()),
        "mean_path_length": float(length.mean()),
        "end": end.tolist(),
    }
    if record:
        out.update(paths=[np.asarray(p) for p in paths], starts=starts, goals=goals, layouts=layouts)
    return out
