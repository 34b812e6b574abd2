"""NavVectorEnv: the native batched gymnasium VectorEnv over one BatchSim (no per-env loop).

Autoreset is SAME_STEP: when an env's episode ends, the returned observation is already the
first of its next episode, and ``info["final_obs"]`` (masked by ``info["_final_obs"]``) holds the
last observation of the finished one, as in gymnasium's SyncVectorEnv SAME_STEP mode.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from expertnav.config import SimConfig
from expertnav.constants import R_COLLISION, R_GOAL
from expertnav.env.nav_env import RESET_NEEDED, RewardFn, action_space, commands, observation_space, sparse_reward
from expertnav.sim import BatchSim
from expertnav.worlds import World

END_CODES = ("", "goal", "collision", "timeout")  #: info["end"] values


class NavVectorEnv(VectorEnv):
    """N robots, one batched simulator. Observations (N, 24) float32, actions (N, 2) in [-1, 1]."""

    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.SAME_STEP, "render_fps": 10}

    def __init__(self, num_envs: int = 4, world: World | str = "training_arena", reward_fn: Optional[RewardFn] = None,
                 sim_config: Optional[SimConfig] = None, goal_distance: Optional[tuple[float, float]] = None,
                 render_mode: Optional[str] = None, **sim_kwargs):
        self.num_envs = int(num_envs)
        self.sim = BatchSim(world, self.num_envs, sim_config or SimConfig(**sim_kwargs), goal_distance=goal_distance)
        self.reward_fn = reward_fn or sparse_reward
        self.single_observation_space = observation_space()
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = render_mode
        self.episode_steps = np.zeros(self.num_envs, dtype=np.int64)
        self._renderer = None
        self._ready = np.zeros(self.num_envs, dtype=bool)  # env k reset (or restored) at least once
        self._all_ready = False

    def reset(self, *, seed: Optional[int | Sequence[int]] = None, options: Optional[dict] = None):
        super().reset(seed=seed if isinstance(seed, int) or seed is None else None)
        if seed is None:
            seeds = [int(s) for s in self.np_random.integers(2**31, size=self.num_envs)]
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = [int(s) for s in seed]
        options = options or {}
        obs = self.sim.reset(seeds=seeds, start=options.get("start"), goal=options.get("goal"))
        self._ready[:] = True
        self._all_ready = True
        return obs.copy(), {"pose": self.sim.pose.copy(), "goal": self.sim.goal.copy()}

    def step(self, actions):
        if not self._all_ready:  # pose and goal would both be (0, 0): a +100 "goal" out of nothing
            raise ResetNeeded(f"{RESET_NEEDED} (envs {np.flatnonzero(~self._ready).tolist()} were never reset)")
        sim = self.sim
        vw = commands(actions, self.num_envs, check_finite=True)  # before the sim steps: NaN would stay in the pose
        obs_prev = None if self.reward_fn is sparse_reward else sim.obs.copy()
        res = sim.step(vw)
        goal, collision, truncated = res.goal, res.collision, res.truncated
        if obs_prev is None:
            rew = np.where(goal, R_GOAL, np.where(collision, R_COLLISION, 0.0))
        else:
            rew = np.asarray(self.reward_fn(obs_prev, res.vw, res.obs, goal, collision), dtype=np.float64)
            if rew.shape != (self.num_envs,):
                raise ValueError(f"reward_fn must return one reward per env, shape ({self.num_envs},), "
                                 f"got shape {rew.shape}")
        terminated = goal | collision
        done = terminated | truncated
        end = goal.astype(np.int64)  # END_CODES index; the three flags exclude each other
        end[collision] = 2
        end[truncated] = 3
        info = {"pose": res.pose, "l_min": res.l_min, "v": res.vw[:, 0], "w": res.vw[:, 1],
                "goal": sim.goal.copy(), "end": end}
        obs = res.obs
        if done.any():
            info["final_obs"] = obs
            info["_final_obs"] = done
            obs = sim.reset(mask=done).copy()
        return obs, rew, terminated, truncated, info

    def state_dict(self) -> dict:
        """The simulator's state (:meth:`expertnav.sim.BatchSim.state_dict`), for exact resumption."""
        return self.sim.state_dict()

    def load_state_dict(self, st: dict) -> None:
        """Restore :meth:`state_dict`; every env then counts as reset (step() and reset() continue)."""
        self.sim.load_state_dict(st)
        self._ready[:] = True
        self._all_ready = True

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from expertnav.env.render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.sim.world)
        return self._renderer.draw(self.sim, 0, None)

    def close_extras(self, **kwargs):
        self._renderer = None
