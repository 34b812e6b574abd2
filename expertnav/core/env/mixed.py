"""MixedVectorEnv: one vector env over several worlds, the envs of each in a NavVectorEnv of its own.

``env.worlds: {training_arena: 8, generated: 8}`` trains envs 0-7 in the arena and envs 8-15 on a
new generated floor per reset: one :class:`~expertnav.core.env.NavVectorEnv` (one BatchSim) per
world, in the order given, their rows concatenated. The trainer sees the interface of a single
NavVectorEnv: ``reset`` / ``step`` with gymnasium's same-step autoreset infos (``final_obs``,
``final_info`` and their masks, only when some env finished), ``state_dict`` / ``load_state_dict``
for an exact resume, and ``goal_distance`` for the curriculum (one range for every part).

Env k of the mix is env ``k - offset`` of its part, and behaves exactly as it does there: a mix
stepped with actions (N, 2) gives the rows the parts give stepped with their slices of them
(tested step for step). ``reset(seed=s)`` seeds env k with ``s + k``, as a NavVectorEnv does, so
part i is reset with ``seed = s + offset_i``.

:func:`make_vector_env` builds a run's env from its ``env`` config section: a NavVectorEnv for one
world (``env.worlds`` unset: the run's bits are those of a single-world env), a MixedVectorEnv for
a mix.
"""

from __future__ import annotations

import numbers
from typing import Optional, Sequence

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from expertnav.core.config import ConfigError, EnvConfig
from expertnav.core.env.nav_env import RewardFn, action_space, as_seed, commands, observation_space, reset_options
from expertnav.core.env.vector import NavVectorEnv, check_reset_mask
from expertnav.core.sim import fixed_rows
from expertnav.core.worlds import WorldError


class MixedVectorEnv(VectorEnv):
    """The envs of ``parts`` (NavVectorEnvs, each over its own world) as one vector env of
    ``sum(part.num_envs)`` envs. Observations (N, 24) float32, actions (N, 2) in [-1, 1].

    Every part must have the same start-goal range (``goal_distance``): the curriculum sets one
    range for all (ValueError otherwise; give ``env.goal_distance`` to set it)."""

    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.SAME_STEP, "render_fps": 10}

    def __init__(self, parts: Sequence[NavVectorEnv]):
        if not parts:
            raise ValueError("a mixed vector env needs at least one part")
        self.parts = list(parts)
        ranges = {tuple(float(x) for x in p.goal_distance) for p in self.parts}
        if len(ranges) > 1:
            names = [f"{p.sim.world.name} {list(p.goal_distance)}" for p in self.parts]
            raise ValueError(f"the worlds of a mix have different start-goal ranges ({', '.join(names)}); "
                             f"set env.goal_distance to give them one")
        sizes = [p.num_envs for p in self.parts]
        self.offsets = np.cumsum([0] + sizes)  #: env rows of part i: offsets[i]:offsets[i + 1]
        self.num_envs = int(self.offsets[-1])
        self.single_observation_space = observation_space()
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        modes = {p.render_mode for p in self.parts}
        self.render_mode = modes.pop() if len(modes) == 1 else None

    def _slices(self):
        return [slice(int(a), int(b)) for a, b in zip(self.offsets[:-1], self.offsets[1:])]

    @property
    def goal_distance(self) -> tuple[float, float]:
        """The start-goal range (m) of every part's next resets (the curriculum sets it)."""
        return tuple(self.parts[0].goal_distance)

    @goal_distance.setter
    def goal_distance(self, rng: tuple[float, float]) -> None:
        for p in self.parts:
            p.goal_distance = rng

    def _part_seeds(self, seed) -> list:
        """``seed`` split over the parts: None -> None each; s -> s + offset_i; a sequence of N -> its slices."""
        if seed is None:
            return [None] * len(self.parts)
        if isinstance(seed, numbers.Integral) or isinstance(seed, (bool, np.bool_)):
            s = as_seed(seed)
            return [s + int(o) for o in self.offsets[:-1]]
        try:
            seeds = list(seed)
        except TypeError:
            raise ValueError(f"seed must be None, an integer or a sequence of {self.num_envs} (integers or None), "
                             f"got {seed!r}") from None
        if len(seeds) != self.num_envs:
            raise ValueError(f"seed: a sequence of seeds needs one per env ({self.num_envs}), got {len(seeds)}")
        return [seeds[sl] for sl in self._slices()]

    def reset(self, *, seed: Optional[int | Sequence[Optional[int]]] = None, options: Optional[dict] = None):
        """As :meth:`NavVectorEnv.reset` over all N envs: ``seed`` (None, s: env k gets s + k, or one per
        env), ``options`` ``reset_mask`` (bool (N,)), ``start`` (N or K, 3), ``goal`` (N or K, 2)."""
        options = reset_options(options, ("start", "goal", "reset_mask"))
        mask = None if options.get("reset_mask") is None else check_reset_mask(options["reset_mask"], self.num_envs)
        sel = np.ones(self.num_envs, dtype=bool) if mask is None else mask
        k = int(sel.sum())
        fixed = {}
        for key, width, name in (("start", 3, "options['start'] (x, y, yaw)"), ("goal", 2, "options['goal'] (x, y)")):
            x = options.get(key)
            if x is not None and mask is not None and np.asarray(x).ndim == 2 and len(x) == self.num_envs != k:
                x = np.asarray(x)[mask]  # N rows given with a mask: the masked ones are taken
            fixed[key] = fixed_rows(x, k, width, name)  # (K, width) rows of the reset envs, checked first
        part_seeds = self._part_seeds(seed)
        super().reset(seed=int(seed) if isinstance(seed, numbers.Integral) else None)
        obs, infos, row = [], [], 0  # row: the next unused row of the fixed (K, ...) arrays
        for p, sl, s in zip(self.parts, self._slices(), part_seeds):
            m = sel[sl]
            n_sel = int(m.sum())
            if n_sel == 0:  # a mask that leaves this part as it is
                obs.append(p.sim.obs.copy())
                infos.append(p._reset_info())
                continue
            opts = {key: v[row:row + n_sel] for key, v in fixed.items() if v is not None}
            if mask is not None:
                opts["reset_mask"] = m.copy()
            o, info = p.reset(seed=s, options=opts or None)
            row += n_sel
            obs.append(o)
            infos.append(info)
        return np.concatenate(obs), {key: np.concatenate([i[key] for i in infos]) for key in infos[0]}

    def step(self, actions):
        """Every part steps its slice of ``actions`` (N, 2); the rows are concatenated, and the
        autoreset keys (``final_obs``, ``final_info`` and masks) are there when any env finished."""
        commands(actions, self.num_envs, check_finite=True)  # the error names the mix's env rows
        a = np.asarray(actions).reshape(self.num_envs, 2)
        outs = [p.step(a[sl]) for p, sl in zip(self.parts, self._slices())]
        obs, rew, term, trunc = (np.concatenate([o[i] for o in outs]) for i in range(4))
        infos = [o[4] for o in outs]
        info = {key: np.concatenate([i[key] for i in infos]) for key in ("pose", "l_min", "v", "w", "goal")}
        if any("final_obs" in i for i in infos):
            done = term | trunc
            final_obs = np.full(self.num_envs, None, dtype=object)
            final_info: dict = {}
            for i, sl in zip(infos, self._slices()):
                if "final_obs" not in i:
                    continue
                final_obs[sl] = i["final_obs"]
                for key, v in i["final_info"].items():
                    if key not in final_info:
                        final_info[key] = np.zeros((self.num_envs,) + v.shape[1:], dtype=v.dtype)
                    final_info[key][sl] = v
            info.update({"final_obs": final_obs, "_final_obs": done, "final_info": final_info, "_final_info": done})
        return obs, rew, term, trunc, info

    def state_dict(self) -> dict:
        """Each part's state (:meth:`NavVectorEnv.state_dict`) and its env count, for exact resumption."""
        return {"parts": [p.state_dict() for p in self.parts], "num_envs": [p.num_envs for p in self.parts]}

    def load_state_dict(self, st: dict) -> None:
        """Restore :meth:`state_dict` (of a mix of the same worlds and counts; ValueError otherwise)."""
        counts = [p.num_envs for p in self.parts]
        if not isinstance(st, dict) or st.get("num_envs") != counts:
            got = st.get("num_envs") if isinstance(st, dict) else type(st).__name__
            raise ValueError(f"the saved env state is not of a mix of {counts} envs (got {got})")
        for p, s in zip(self.parts, st["parts"]):
            p.load_state_dict(s)

    def render(self) -> Optional[tuple[np.ndarray, ...]]:
        """One (H, W, 3) uint8 frame per env, the parts' frames in order (None without a render_mode)."""
        if self.render_mode != "rgb_array":
            return None
        return tuple(f for p in self.parts for f in p.render())

    def close_extras(self, **kwargs):
        for p in self.parts:
            p.close(**kwargs)


def make_vector_env(cfg: EnvConfig, reward_fn: Optional[RewardFn] = None) -> NavVectorEnv | MixedVectorEnv:
    """The training env of an ``env`` config section: a NavVectorEnv of ``cfg.num_envs`` envs in
    ``cfg.world``, or with ``cfg.worlds`` a MixedVectorEnv of one NavVectorEnv per world. A world
    that does not load raises ConfigError naming its key (``env.worlds.NAME``)."""
    sim_config = cfg.sim
    if cfg.worlds is None:
        return NavVectorEnv(cfg.num_envs, cfg.world, reward_fn=reward_fn, sim_config=sim_config,
                            goal_distance=cfg.goal_distance)
    parts = []
    for world, n in cfg.worlds.items():
        try:
            parts.append(NavVectorEnv(n, world, reward_fn=reward_fn, sim_config=sim_config,
                                      goal_distance=cfg.goal_distance))
        except (WorldError, FileNotFoundError) as e:
            raise ConfigError(f"env.worlds.{world}: {e}") from None
    try:
        return MixedVectorEnv(parts)
    except ValueError as e:
        raise ConfigError(f"env.worlds: {e}") from None


__all__ = ["MixedVectorEnv", "make_vector_env"]
