"""NavVectorEnv: the native batched gymnasium VectorEnv over one BatchSim (no per-env loop).

Env k behaves as a :class:`~expertnav.core.env.NavEnv` seeded ``s + k`` under gymnasium's
SyncVectorEnv with ``autoreset_mode=SAME_STEP`` (tested against it), with one simulator step
for all N envs.

**Autoreset (SAME_STEP).** When env k's episode ends (terminated: goal or collision; truncated:
``max_steps``), it resets inside the same step: ``obs[k]`` is the first observation of its next
episode, and the step's ``info`` carries, exactly as SyncVectorEnv's SAME_STEP mode does,

- ``final_obs``: object array (N,), the last observation (24,) of each finished episode, None
  for the envs that did not finish; ``_final_obs``: bool (N,), which envs finished;
- ``final_info``: the finished episodes' per-env info, a dict of arrays (N, ...) whose rows of
  unfinished envs are zero, each key with its ``_key`` mask; ``_final_info``: bool (N,);

and none of these keys when no episode ended. ``final_info["end"]`` says why, as an index into
:data:`END_CODES` (1 goal, 2 collision, 3 timeout). :func:`real_next_obs` gives the dense (N, 24)
next observations of the step's transitions (final_obs rows in place of the reset ones).

**Per-env info** (dense arrays over all N envs, no ``_key`` masks: every env has every key):
``pose`` (N, 3) [x, y, yaw], ``l_min`` (N,) m, ``v``, ``w`` (N,) the executed command, and
``goal`` (N, 2) the goal position. Like ``obs``, they describe each env's current episode: for an
env that just reset, its new start (pose, l_min of the new scan, v = w = 0, the new goal); the
finished episode's values are in ``final_info``. ``reset()`` returns ``pose``, ``l_min``, ``goal``.

**Seeding.** ``reset(seed=s)`` seeds env k with ``s + k`` (and ``np_random`` with s); a sequence
gives one seed per env, None entries continuing that env's stream; ``reset()`` continues every
env's own stream, as autoreset and ``NavEnv.reset()`` do (an env never reset draws its seed from
``np_random``). ``options["reset_mask"]`` (bool (N,)) resets only those envs; ``options``
``start`` / ``goal`` fix the start pose / goal of the envs reset; any other key raises ValueError.

**Checks.** step() before reset() raises gymnasium's ResetNeeded; non-finite actions raise
ValueError naming the env rows (finite ones are clipped to [-1, 1]); a ``reward_fn`` must return
shape (N,); a non-finite or wrongly shaped ``start`` / ``goal`` raises ValueError before any
env or stream changes. ``render()`` (render_mode 'rgb_array') returns one frame per env, as SyncVectorEnv.
``max_episode_steps`` (which make_vec passes) sets ``SimConfig.max_steps``.
"""

from __future__ import annotations

import dataclasses
import numbers
from typing import Optional, Sequence

import numpy as np
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from expertnav.core.config import SimConfig
from expertnav.core.constants import R_COLLISION, R_GOAL
from expertnav.core.env.nav_env import (RESET_NEEDED, RewardFn, action_space, as_seed, commands, observation_space,
                                   reset_options, sparse_reward, whole_number)
from expertnav.core.sim import BatchSim, fixed_rows
from expertnav.core.worlds import World

END_CODES = ("", "goal", "collision", "timeout")  #: info["final_info"]["end"] values


def real_next_obs(next_obs: np.ndarray, info: dict) -> np.ndarray:
    """The next observation (N, 24) of each env's transition in this step: ``next_obs``, except
    that an env that finished (and so reset) gets its ``info["final_obs"]`` row (a new array
    then; ``next_obs`` itself when no env finished)."""
    if "final_obs" not in info:
        return next_obs
    done = info["_final_obs"]
    out = next_obs.copy()
    out[done] = np.stack(info["final_obs"][done])
    return out


def check_reset_mask(mask, n: int) -> np.ndarray:
    """``options["reset_mask"]`` checked as gymnasium's SyncVectorEnv checks it: a bool ndarray (n,)
    with at least one True (TypeError / ValueError otherwise)."""
    if not isinstance(mask, np.ndarray):
        raise TypeError(f"options['reset_mask'] must be a numpy array, got {type(mask)}")
    if mask.shape != (n,):
        raise ValueError(f"options['reset_mask'] must have shape ({n},), got {mask.shape}")
    if mask.dtype != np.bool_:
        raise TypeError(f"options['reset_mask'] must have dtype=np.bool_, got {mask.dtype}")
    if not mask.any():
        raise ValueError("options['reset_mask'] must select at least one env")
    return mask.copy()


def _rows(x, mask: Optional[np.ndarray]):
    """start / goal rows for the reset envs: all N rows, or with a reset_mask either the masked
    envs' rows (K, ...) or N rows of which the masked ones are taken."""
    if x is None or mask is None:
        return x
    try:
        x = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        return x  # fixed_rows names the option
    k = int(mask.sum())
    return x[mask] if x.ndim == 2 and x.shape[0] == mask.size and k != mask.size else x


def _with_episode_steps(cfg: SimConfig, max_episode_steps, explicit: bool) -> SimConfig:
    """``cfg`` with ``max_steps = max_episode_steps`` (gymnasium's name, which make_vec passes:
    the registered 500 when the caller gives none). A ``max_steps`` given as well must agree."""
    m = whole_number(max_episode_steps, 1)
    if m is None:
        raise ValueError(f"max_episode_steps must be an integer >= 1 (the simulator always truncates), "
                         f"got {max_episode_steps!r}")
    if explicit and cfg.max_steps != m:
        raise ValueError(f"max_episode_steps={m} and max_steps={cfg.max_steps} disagree; gymnasium.make_vec passes "
                         f"the registered max_episode_steps when none is given, so set the episode length with "
                         f"max_episode_steps alone (or both to the same value)")
    return dataclasses.replace(cfg, max_steps=m)


class NavVectorEnv(VectorEnv):
    """N robots, one batched simulator. Observations (N, 24) float32, actions (N, 2) in [-1, 1]."""

    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.SAME_STEP, "render_fps": 10}
    _spec = None

    def __init__(self, num_envs: int = 4, world: World | str = "training_arena", reward_fn: Optional[RewardFn] = None,
                 sim_config: Optional[SimConfig] = None, goal_distance: Optional[tuple[float, float]] = None,
                 render_mode: Optional[str] = None, max_episode_steps: Optional[int] = None, **sim_kwargs):
        if whole_number(num_envs, 1) is None:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r} "
                             "(for a window, wrap the env in gymnasium.wrappers.vector.HumanRendering)")
        self.num_envs = int(num_envs)
        cfg = sim_config or SimConfig(**sim_kwargs)
        if max_episode_steps is not None:
            cfg = _with_episode_steps(cfg, max_episode_steps, sim_config is not None or "max_steps" in sim_kwargs)
        self.sim = BatchSim(world, self.num_envs, cfg, goal_distance=goal_distance)
        self.reward_fn = reward_fn or sparse_reward
        self.single_observation_space = observation_space()
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = render_mode
        self.episode_steps = np.zeros(self.num_envs, dtype=np.int64)
        self._renderer = None
        # env k reset (or restored) at least once: it may step, and an unseeded reset continues its stream
        self._ready = np.zeros(self.num_envs, dtype=bool)
        self._all_ready = False

    @property
    def spec(self):
        """The EnvSpec make_vec sets, its ``max_episode_steps`` the simulator's ``max_steps``."""
        return self._spec

    @spec.setter
    def spec(self, spec) -> None:
        if spec is not None and spec.max_episode_steps != self.sim.cfg.max_steps:
            spec = dataclasses.replace(spec, max_episode_steps=self.sim.cfg.max_steps)
        self._spec = spec

    @property
    def goal_distance(self) -> tuple[float, float]:
        """The start-goal range (m) of the next resets: the simulator's (the curriculum sets it)."""
        return tuple(self.sim.goal_distance)

    @goal_distance.setter
    def goal_distance(self, rng: tuple[float, float]) -> None:
        self.sim.goal_distance = rng

    def _seeds(self, seed) -> list[Optional[int]]:
        """One seed (or None) per env: None -> all None; s -> s, s + 1, ...; else a sequence of N."""
        n = self.num_envs
        if seed is None:
            return [None] * n
        if isinstance(seed, numbers.Integral) or isinstance(seed, (bool, np.bool_)):
            s = as_seed(seed)
            return [s + k for k in range(n)]
        try:
            seeds = list(seed)
        except TypeError:
            raise ValueError(f"seed must be None, an integer or a sequence of {n} (integers or None), "
                             f"got {seed!r}") from None
        if len(seeds) != n:
            raise ValueError(f"seed: a sequence of seeds needs one per env ({n}), got {len(seeds)}")
        return [as_seed(s, f"seed[{k}]") for k, s in enumerate(seeds)]

    def reset(self, *, seed: Optional[int | Sequence[Optional[int]]] = None, options: Optional[dict] = None):
        """Reset every env, or with ``options["reset_mask"]`` (bool (N,)) only those, and return all
        N observations. ``seed``: None (continue each env's stream), an int s (env k gets s + k) or
        one int-or-None per env; with a mask only the masked envs' seeds are used. ``options``
        ``start`` (N or K, 3) / ``goal`` (N or K, 2) fix the reset envs' start pose and goal."""
        options = reset_options(options, ("start", "goal", "reset_mask"))
        mask = None if options.get("reset_mask") is None else check_reset_mask(options["reset_mask"], self.num_envs)
        k = self.num_envs if mask is None else int(mask.sum())
        start = fixed_rows(_rows(options.get("start"), mask), k, 3, "options['start'] (x, y, yaw)")
        goal = fixed_rows(_rows(options.get("goal"), mask), k, 2, "options['goal'] (x, y)")
        seeds = self._seeds(seed)
        # an int seeds np_random too (as VectorEnv does); a sequence leaves it as it is
        super().reset(seed=seeds[0] if isinstance(seed, numbers.Integral) else None)
        sel = np.ones(self.num_envs, dtype=bool) if mask is None else mask
        none = np.array([s is None for s in seeds])
        fresh = np.flatnonzero(sel & none & ~self._ready)
        if fresh.size:  # never reset and no seed: draw one from np_random, as NavEnv.reset() does
            for k, s in zip(fresh.tolist(), self.np_random.integers(2**31, size=fresh.size).tolist()):
                seeds[k] = s
            none[fresh] = False
        give = sel & ~none
        if give.any():  # the other envs continue their own streams, as autoreset does
            self.sim.seed([seeds[k] for k in np.flatnonzero(give).tolist()], mask=give)
        obs = self.sim.reset(mask=mask, start=start, goal=goal)
        self._ready |= sel
        self._all_ready = bool(self._ready.all())
        return obs.copy(), self._reset_info()

    def _reset_info(self) -> dict:
        """Every env's pose [x, y, yaw], l_min (m) and goal [x, y] (dense (N, ...) arrays)."""
        sim = self.sim
        return {"pose": sim.pose.copy(), "l_min": sim.scan.min(axis=1), "goal": sim.goal.copy()}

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
        obs = res.obs
        if not done.any():
            info = {"pose": res.pose, "l_min": res.l_min, "v": res.vw[:, 0], "w": res.vw[:, 1],
                    "goal": sim.goal.copy()}
            return obs, rew, terminated, truncated, info
        idx = np.flatnonzero(done)
        final_obs = np.full(self.num_envs, None, dtype=object)
        final_obs[idx] = np.fromiter(obs[idx], dtype=object, count=idx.size)  # row copies
        end = goal.astype(np.int64)  # END_CODES index; the three flags exclude each other
        end[collision] = 2
        end[truncated] = 3
        d2 = done[:, None]
        final_info = {"pose": np.where(d2, res.pose, 0.0), "l_min": np.where(done, res.l_min, 0.0),
                      "v": np.where(done, res.vw[:, 0], 0.0), "w": np.where(done, res.vw[:, 1], 0.0),
                      "goal": np.where(d2, sim.goal, 0.0), "end": end}
        final_info.update({f"_{k}": done for k in list(final_info)})
        obs = sim.reset(mask=done).copy()
        l_min = res.l_min.copy()
        l_min[idx] = sim.scan[idx].min(axis=1)
        info = {"pose": sim.pose.copy(), "l_min": l_min, "v": sim.last_cmd[:, 0].copy(),
                "w": sim.last_cmd[:, 1].copy(), "goal": sim.goal.copy(),
                "final_obs": final_obs, "_final_obs": done, "final_info": final_info, "_final_info": done}
        return obs, rew, terminated, truncated, info

    def state_dict(self) -> dict:
        """The simulator's state (:meth:`expertnav.core.sim.BatchSim.state_dict`), for exact resumption."""
        return self.sim.state_dict()

    def load_state_dict(self, st: dict) -> None:
        """Restore :meth:`state_dict`; every env then counts as reset (step() and reset() continue)."""
        self.sim.load_state_dict(st)
        self._ready[:] = True
        self._all_ready = True

    def render(self) -> Optional[tuple[np.ndarray, ...]]:
        """One (H, W, 3) uint8 frame per env, as SyncVectorEnv.render returns them (None without a
        render_mode); gymnasium's vector HumanRendering and RecordVideo tile them."""
        if self.render_mode != "rgb_array":
            return None
        from expertnav.core.env.render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.sim.world)
        return tuple(self._renderer.draw(self.sim, k, None) for k in range(self.num_envs))

    def close_extras(self, **kwargs):
        self._renderer = None
