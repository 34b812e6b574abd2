"""Peer check: Stable-Baselines3's TD3 (its default MLP policy and replay buffer) on
``expertnav/Nav-v0`` with the ``hc_obs`` reward, evaluated exactly as our runs are.

A benchmark, not a test: ``expertnav reproduce --peer`` (or :func:`run_sb3_peer`) trains it for the
same env-step budget as "ours w/ buffer" and writes ``DIR/sb3_peer/result.json`` with its success
rate on the fixed evaluation pairs and its Table 5 row.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Optional

import numpy as np


def run_sb3_peer(out: str | Path, steps: int, demos: str | Path, seed: int = 0, eval_episodes: int = 100,
                 eval_seed: int = 12345, coefficients: Optional[dict] = None, progress: bool = False) -> dict:
    """Train SB3 TD3 for ``steps`` env steps and evaluate it; returns and writes the result."""
    import torch
    from stable_baselines3 import TD3
    from stable_baselines3.common.noise import NormalActionNoise

    from expertnav.env import NavEnv
    from expertnav.evaluate import evaluate_policy
    from expertnav.rewards import make_reward
    from expertnav.rollout import rollout_pairs

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    env = NavEnv("training_arena", reward_fn=make_reward("hc_obs"))
    # SB3 defaults throughout, except Gaussian exploration noise (SB3's TD3 has none by default;
    # 0.1 is the value of its documentation's example and of rl-baselines3-zoo)
    model = TD3("MlpPolicy", env, seed=seed, verbose=0, device="cpu",
                action_noise=NormalActionNoise(np.zeros(2), 0.1 * np.ones(2)))
    t0 = time.time()
    model.learn(total_timesteps=int(steps), progress_bar=progress)
    wall = time.time() - t0
    model.save(out / "sb3_td3")

    def policy(obs: np.ndarray) -> np.ndarray:
        return model.predict(obs, deterministic=True)[0]

    ev = rollout_pairs(policy, "training_arena", episodes=eval_episodes, seed=eval_seed, goal_distance=(1.5, 6.0))
    summary = evaluate_policy(policy, demos, out / "eval", episodes=eval_episodes, coefficients=coefficients,
                              train_world="training_arena", label="SB3 TD3", verbose=False)
    t5 = json.loads((out / "eval" / "table5.json").read_text())["policy"]
    res = {"steps": int(steps), "wall": wall, "success": ev["success"], "collision": ev["collision"],
           "timeout": ev["timeout"], "table5": t5, "seed": seed,
           "note": "stable-baselines3 TD3, MlpPolicy defaults, its replay buffer, hc_obs reward"}
    (out / "result.json").write_text(json.dumps(res, indent=2))
    del summary
    return res
