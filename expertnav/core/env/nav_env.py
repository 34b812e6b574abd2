"""NavEnv: one robot as a gymnasium.Env over a BatchSim of size 1.

- **Spaces**: observation Box(24) float32 (eq 15: 20 lidar bags, delta, theta, v_{t-1},
  w_{t-1}); action Box(-1, 1, (2,)), executed as v = (a0 + 1) / 2 m/s, w = a1 rad/s. Finite
  actions outside [-1, 1] are clipped; a non-finite one (NaN, +-inf) raises ValueError before
  the simulator steps (it would put NaN in the pose for the rest of the episode).
- **Episodes**: terminated at the goal (delta < 0.3 m) or a collision, truncated at
  ``SimConfig.max_steps`` (500). ``gymnasium.make`` adds TimeLimit at the registered
  ``max_episode_steps=500`` (or the ``max_episode_steps`` given to it): an episode ends at the
  smaller of the two, so a longer one needs both ``max_steps`` and ``max_episode_steps``.
- **Reset options**: ``start`` (x, y, yaw) and ``goal`` (x, y), finite; any other key raises
  ValueError, and a bad value leaves the env as it was. With only one of them given, the other is
  sampled within the world's goal distance of it (SpawnError where no free place is that near).
- **Order**: ``step()`` before the first ``reset()`` (or :meth:`NavEnv.load_state_dict`) raises
  gymnasium's ResetNeeded.
- **Seeding**: ``reset(seed=s)`` (a non-negative int; numpy integers too) reseeds the env's own
  stream; ``reset()`` continues it, except the very first reset, which draws a seed from
  ``np_random``. Env k of :class:`~expertnav.core.env.NavVectorEnv` seeded s is this env seeded s + k.
- **Reward**: ``reward_fn(obs, vw, next_obs, goal, collision)`` gets batches of one and must return
  one reward (shape (1,) or a scalar; else ValueError); the default is the eq 18 terminals.
- **info**: reset: ``pose``, ``l_min``, ``goal``; step: also ``v``, ``w`` (the executed command) and
  ``end`` (None, 'goal', 'collision' or 'timeout').
"""

from __future__ import annotations

import math
import numbers
from typing import Any, Callable, Optional

import gymnasium as gym
import numpy as np
from gymnasium.error import ResetNeeded

from expertnav.core.config import SimConfig
from expertnav.core.constants import MAX_RANGE, OBS_DIM, R_COLLISION, R_GOAL
from expertnav.core.sim import BatchSim, StepResult, fixed_rows
from expertnav.core.worlds import World

#: gymnasium's OrderEnforcing message; the envs raise gymnasium.error.ResetNeeded with it
RESET_NEEDED = "Cannot call env.step() before calling env.reset()"

RewardFn = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def sparse_reward(obs, vw, next_obs, goal, collision) -> np.ndarray:
    """Eq 18 terminals with a zero immediate reward (the default until a reward is chosen)."""
    return np.where(goal, R_GOAL, np.where(collision, R_COLLISION, 0.0))


def observation_space() -> gym.spaces.Box:
    """Box(24) of eq 15. delta is bounded only by float32: a goal may be given anywhere
    (``options["goal"]``), so no distance in metres bounds it."""
    low = np.array([0.0] * 20 + [0.0, -np.pi, 0.0, -1.0], dtype=np.float32)
    high = np.array([MAX_RANGE] * 20 + [np.finfo(np.float32).max, np.pi, 1.0, 1.0], dtype=np.float32)
    return gym.spaces.Box(low, high, shape=(OBS_DIM,), dtype=np.float32)


def action_space() -> gym.spaces.Box:
    return gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)


def commands(actions, n: int, check_finite: bool = False) -> np.ndarray:
    """The executed commands (n, 2) of actor actions: ``action_to_command(np.clip(a, -1, 1))``
    (v = (a0 + 1) / 2, w = a1), the same float64 arithmetic with fewer temporaries.

    ``check_finite`` (the envs set it): a non-finite action (NaN, +-inf) raises ValueError naming
    the env rows, where the bare arithmetic passes NaN through as np.clip does."""
    a = np.asarray(actions, dtype=np.float64).reshape(n, 2)
    if n == 1:  # Python floats: no ufunc dispatch for two numbers (NaN passes through as in np.clip)
        a0, a1 = a[0].tolist()
        if check_finite and not (math.isfinite(a0) and math.isfinite(a1)):
            raise ValueError(f"actions must be finite; env row 0 got {[a0, a1]}")
        a0 = -1.0 if a0 < -1.0 else (1.0 if a0 > 1.0 else a0)
        a1 = -1.0 if a1 < -1.0 else (1.0 if a1 > 1.0 else a1)
        return np.array([[(a0 + 1.0) * 0.5, a1]])
    if check_finite and not np.isfinite(a).all():
        bad = np.flatnonzero(~np.isfinite(a).all(axis=1))
        raise ValueError(f"actions must be finite; env rows {bad.tolist()} got {a[bad].tolist()}")
    a = np.minimum(np.maximum(a, -1.0), 1.0)
    v = a[:, 0]
    v += 1.0
    v *= 0.5
    return a


def whole_number(x, least: int) -> Optional[int]:
    """``x`` as a Python int if it is an integer (numpy's too; not a bool) >= ``least``, else None."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, numbers.Integral) or x < least:
        return None
    return int(x)


def reset_options(options: Optional[dict], known: tuple[str, ...]) -> dict:
    """``options`` (None -> {}) with every key in ``known``; an unknown key (a typo such as
    ``"Start"``, which would otherwise be ignored) raises ValueError naming the known ones."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
    unknown = sorted(str(k) for k in options if k not in known)
    if unknown:
        raise ValueError(f"reset options {unknown} are not known; known: {list(known)}")
    return options


def as_seed(seed, what: str = "seed") -> Optional[int]:
    """``seed`` as a Python int (numpy integers too), or None; anything else raises ValueError."""
    if seed is None:
        return None
    s = whole_number(seed, 0)
    if s is None:
        raise ValueError(f"{what} must be a non-negative integer or None, got {seed!r}")
    return s


def end_reason(res: StepResult, k: int) -> Optional[str]:
    if res.goal[k]:
        return "goal"
    if res.collision[k]:
        return "collision"
    if res.truncated[k]:
        return "timeout"
    return None


def step_info(sim: BatchSim, res: StepResult, k: int) -> dict[str, Any]:
    """info of env k: pose [x, y, yaw], l_min (m), executed (v, w), why the episode ended."""
    return {"pose": res.pose[k].copy(), "l_min": float(res.l_min[k]), "v": float(res.vw[k, 0]),
            "w": float(res.vw[k, 1]), "goal": sim.goal[k].copy(), "end": end_reason(res, k)}


class NavEnv(gym.Env):
    """Goal-reaching with lidar. Observation Box(24) float32 (20 bags, delta, theta, v_{t-1},
    w_{t-1}); action Box(-1, 1, (2,)) mapped to v = (a0 + 1) / 2 m/s, w = a1 rad/s. Out-of-range
    actions are clipped; a non-finite one raises ValueError before the simulator steps."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(self, world: World | str = "training_arena", reward_fn: Optional[RewardFn] = None,
                 render_mode: Optional[str] = None, sim_config: Optional[SimConfig] = None,
                 goal_distance: Optional[tuple[float, float]] = None, **sim_kwargs):
        cfg = sim_config or SimConfig(**sim_kwargs)
        self.sim = BatchSim(world, 1, cfg, goal_distance=goal_distance)
        self.reward_fn = reward_fn or sparse_reward
        self.observation_space = observation_space()
        self.action_space = action_space()
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self._trail: list[np.ndarray] = []
        self._renderer = None
        self._seeded = False  # reset (or restored) at least once: step() may run, reset() continues the stream

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        seed = as_seed(seed)
        options = reset_options(options, ("start", "goal"))
        start = fixed_rows(options.get("start"), 1, 3, "options['start'] (x, y, yaw)")
        goal = fixed_rows(options.get("goal"), 1, 2, "options['goal'] (x, y)")
        super().reset(seed=seed)
        if seed is None and not self._seeded:
            seed = int(self.np_random.integers(2**31))
        obs = self.sim.reset(seeds=None if seed is None else [seed], start=start, goal=goal)
        self._seeded = True
        self._trail = [self.sim.pose[0, :2].copy()]
        info = {"pose": self.sim.pose[0].copy(), "l_min": float(self.sim.scan[0].min()),
                "goal": self.sim.goal[0].copy()}
        if self.render_mode == "human":
            self.render()
        return obs[0].copy(), info

    def step(self, action):
        if not self._seeded:  # pose and goal would both be (0, 0): a +100 "goal" out of nothing
            raise ResetNeeded(RESET_NEEDED)
        sim = self.sim
        vw = commands(action, 1, check_finite=True)
        if self.reward_fn is sparse_reward:  # eq 18 terminals only: no need for the previous obs
            res = sim.step(vw)
            r = R_GOAL if res.goal[0] else (R_COLLISION if res.collision[0] else 0.0)
        else:
            obs_prev = sim.obs.copy()
            res = sim.step(vw)
            r = np.asarray(self.reward_fn(obs_prev, res.vw, res.obs, res.goal, res.collision), dtype=np.float64)
            if r.shape not in ((), (1,)):  # the batch is one env: one reward
                raise ValueError(f"reward_fn must return one reward for NavEnv's batch of one (shape (1,) or a "
                                 f"scalar), got shape {r.shape}")
            r = float(r.reshape(-1)[0])
        self._trail.append(res.pose[0, :2].copy())
        if self.render_mode == "human":
            self.render()
        return (res.obs[0], r, bool(res.goal[0] or res.collision[0]), bool(res.truncated[0]),
                step_info(sim, res, 0))

    def state_dict(self) -> dict:
        """The simulator's state (:meth:`expertnav.core.sim.BatchSim.state_dict`), for exact resumption."""
        return self.sim.state_dict()

    def load_state_dict(self, st: dict) -> None:
        """Restore :meth:`state_dict`; the env then counts as reset (step() and reset() continue)."""
        self.sim.load_state_dict(st)
        self._seeded = True
        self._trail = [self.sim.pose[0, :2].copy()]

    def render(self):
        from expertnav.core.env.render import Renderer

        if self.render_mode is None:
            return None
        if self._renderer is None:
            self._renderer = Renderer(self.sim.world)
        frame = self._renderer.draw(self.sim, 0, np.asarray(self._trail))
        if self.render_mode == "human":
            self._renderer.show(frame)
            return None
        return frame

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
