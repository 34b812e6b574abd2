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


def _tqdm_callback(total: int):
    """A tqdm progress bar for SB3's ``learn`` (its own bar needs ``rich``, which we do not install)."""
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm import tqdm

    class _Bar(BaseCallback):
        def _on_training_start(self) -> None:
            self.bar = tqdm(total=total, desc="SB3 TD3 peer", unit="step", mininterval=5.0)

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    return _Bar()


def sb3_td3(out: Path, reward_fn, seed: int = 0, num_envs: int = 16, updates_per_step: float = 0.25,
            world: str = "training_arena"):
    """SB3's TD3 on ``num_envs`` copies of ``expertnav/Nav-v0`` in ``world`` with ``reward_fn`` (an
    eq-18 reward, :func:`expertnav.method.rewards.make_reward`), logging CSV into ``out/sb3_logs``.

    SB3's defaults throughout (MlpPolicy [400, 300], batch 256, Adam 1e-3, its replay buffer), except
    ``num_envs * updates_per_step`` gradient steps per vector step and Gaussian exploration noise
    0.1 (SB3's TD3 has none by default; 0.1 is the value of its documentation's example and of
    rl-baselines3-zoo). Torch runs on one thread, as our learner does."""
    import torch
    from stable_baselines3 import TD3
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.noise import NormalActionNoise

    from expertnav.core.env import ENV_ID, register_envs

    torch.set_num_threads(1)
    register_envs()
    env = make_vec_env(ENV_ID, n_envs=num_envs, seed=seed, env_kwargs={"world": world, "reward_fn": reward_fn})
    gradient_steps = max(1, int(round(num_envs * updates_per_step)))
    model = TD3("MlpPolicy", env, seed=seed, verbose=0, device="cpu", gradient_steps=gradient_steps,
                action_noise=NormalActionNoise(np.zeros(2), 0.1 * np.ones(2)))
    # its training stats as CSV in the run folder (SB3's default logger makes a folder in /tmp)
    model.set_logger(configure(str(out / "sb3_logs"), ["csv"]))
    return model


def run_sb3_peer(out: str | Path, steps: int, demos: str | Path, seed: int = 0, eval_episodes: int = 100,
                 eval_seed: int = 12345, coefficients: Optional[dict] = None, progress: bool = False,
                 num_envs: int = 16, updates_per_step: float = 0.25) -> dict:
    """Train SB3 TD3 (:func:`sb3_td3`, ``hc_obs`` reward) for ``steps`` env steps and evaluate it;
    returns and writes the result.

    ``num_envs`` copies of ``expertnav/Nav-v0`` in SB3's ``DummyVecEnv`` and
    ``num_envs * updates_per_step`` gradient steps per vector step: the env steps and the number of
    updates of our recipe (16 envs, 0.25 updates per env step). ``num_envs=1, updates_per_step=1``
    is SB3's single-env default (one update per env step, 4x our updates: ~2 h for 300k steps here).
    """
    from expertnav.experiments.evaluate import evaluate_policy
    from expertnav.method.rewards import make_reward
    from expertnav.core.rollout import rollout_pairs

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    model = sb3_td3(out, make_reward("hc_obs"), seed, num_envs, updates_per_step)
    gradient_steps = model.gradient_steps
    t0 = time.time()
    model.learn(total_timesteps=int(steps), callback=_tqdm_callback(int(steps)) if progress else None)
    wall = time.time() - t0
    model.save(out / "sb3_td3")

    def policy(obs: np.ndarray) -> np.ndarray:
        return model.predict(obs, deterministic=True)[0]

    ev = rollout_pairs(policy, "training_arena", episodes=eval_episodes, seed=eval_seed, goal_distance=(1.5, 6.0))
    summary = evaluate_policy(policy, demos, out / "eval", episodes=eval_episodes, coefficients=coefficients,
                              train_world="training_arena", label="SB3 TD3", verbose=False)
    t5 = summary["table5"]["policy"]  # the row also written to eval/table5.json
    res = {"steps": int(steps), "wall": wall, "success": ev["success"], "collision": ev["collision"],
           "timeout": ev["timeout"], "table5": t5, "seed": seed,
           "num_envs": num_envs, "gradient_steps_per_vec_step": gradient_steps,
           "updates": int(model._n_updates),
           "note": "stable-baselines3 TD3, MlpPolicy defaults, its replay buffer, hc_obs reward"}
    (out / "result.json").write_text(json.dumps(res, indent=2))
    return res
