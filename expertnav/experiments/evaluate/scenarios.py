"""The scenario worlds against the scripted expert (Figure 5), and generalization to an unseen world."""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from expertnav.experiments.evaluate.common import (END_NAMES, GENERALIZATION_SEED, PolicyFn, _expert_reward, _mean,
                                       _sim_config, l2_to_path)
from expertnav.experiments.evaluate.rollouts import rollout_fixed


def scripted_expert_path(world, seed: int = 0, sim_config=None) -> Optional[dict]:
    """Drive the scripted expert from the world's fixed start to its goal; poses (T+1, 3) and the
    outcome, or None when it has no path."""
    from expertnav.method.demos.record import Recorder
    from expertnav.method.demos.scripted import ScriptedExpert
    from expertnav.core.sim import BatchSim

    sim = BatchSim(world, 1, _sim_config(sim_config))
    kw = {}
    if world.start is not None and world.goal is not None:
        kw = {"start": np.asarray([world.start]), "goal": np.asarray([world.goal])}
    sim.reset(seeds=[seed], **kw)
    rec = Recorder(sim, source="scripted", world=world.name, world_seed=seed)
    drv = ScriptedExpert(world)
    if not drv.reset(rec.start, rec.goal, sim.layout(0), seed=seed):
        return None
    while rec.outcome is None:
        rec.step(drv.act(rec.state()))
    poses = np.vstack([rec.arrays()["pose"], sim.pose[0:1]])
    return {"path": poses, "end": rec.outcome, "steps": len(rec)}


def evaluate_scenarios(policy: PolicyFn, names: Optional[Sequence[str]] = None, sim_config=None,
                       coefficients=None, with_expert: bool = True) -> list[dict]:
    """Every ``scenarios/`` world from its fixed start/goal: the policy's rollout and, with
    ``with_expert``, the scripted expert's path and the policy's L2 to it."""
    from expertnav.core.worlds import load_world, scenario_names

    reward_fn = _expert_reward(coefficients)
    out = []
    for name in (scenario_names() if names is None else names):
        world = load_world(name)
        if world.start is None or world.goal is None:
            continue
        r = rollout_fixed(policy, world, [world.start], [world.goal], seeds=[0], sim_config=sim_config,
                          reward_fn=reward_fn)
        rec = {"world": name, "end": END_NAMES[int(r["end"][0])], "steps": int(r["steps"][0]),
               "r_ep": float(r["r_ep"][0]), "path_length": float(r["path_length"][0]),
               "v_mean": _mean(r["vw"][0][:, 0]), "abs_w_mean": _mean(np.abs(r["vw"][0][:, 1])),
               "_world": world, "_path": r["paths"][0]}
        if with_expert:
            try:
                ex = scripted_expert_path(world, sim_config=sim_config)
            except Exception as e:  # the expert is optional: never let it break an evaluation
                ex, rec["expert_error"] = None, f"{type(e).__name__}: {e}"
            if ex is not None:
                rec.update(expert_end=ex["end"], expert_steps=ex["steps"],
                           step_delta=rec["steps"] - ex["steps"],
                           l2=l2_to_path(r["paths"][0][:, :2], ex["path"][:, :2]), _expert_path=ex["path"])
        out.append(rec)
    return out


def default_generalization_world(train_world: Optional[str]) -> str:
    """'expert_hall' unless the policy trained there, else 'training_arena'."""
    return "training_arena" if train_world is not None and Path(str(train_world)).stem == "expert_hall" \
        else "expert_hall"


def generalization(policy: PolicyFn, world: str, episodes: int = 100, seed: int = GENERALIZATION_SEED,
                   sim_config=None) -> dict:
    """success / collision / timeout, mean steps and mean path length on ``episodes`` random pairs
    (the world's own spawn distances)."""
    from expertnav.core.rollout import rollout_pairs

    res = rollout_pairs(policy, world, episodes=episodes, seed=seed, goal_distance=None,
                        sim_config=_sim_config(sim_config))
    return {"world": str(world), "episodes": int(episodes), "seed": int(seed),
            **{k: res[k] for k in ("success", "collision", "timeout", "mean_steps", "mean_path_length")}}
