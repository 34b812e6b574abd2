"""A new generated building floor for an env at each of its resets (``env.world: generated``).

For a world with ``World.floors`` (:func:`~expertnav.core.worlds.floors_world`) the simulator draws,
at every reset of env k, a floor seed from the env's own generator (``BatchSim.rng(k)``), the floor
:func:`~expertnav.core.worlds.generate_building` makes of it with the world's parameters, its
occupancy grid (:func:`~expertnav.core.worlds.rasterize` at 0.05 m, every obstacle drawn) into env
k's slot of the :class:`~expertnav.core.sim.maps.GridStack`, and a task on it
(:class:`~expertnav.core.buildings.TaskSampler`): a start and a goal within the env's goal
distance that the global planner joins, so a collision-free path exists. Everything is a function
of the env's seed: the same seed gives the same floors and tasks, reset after reset.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from expertnav.core.buildings import EVAL_FLOOR_SEED0, Task, TaskSampler
from expertnav.core.sim.maps import GridStack
from expertnav.core.sim.spawn import SpawnError
from expertnav.core.worlds import DEFAULT_RESOLUTION, BuildingParams, World, generate_building

#: floor seeds are drawn uniformly from [0, SEED_RANGE): below the evaluation's held-out floors
SEED_RANGE = EVAL_FLOOR_SEED0


def grid_shape(params: BuildingParams, resolution: float = DEFAULT_RESOLUTION) -> tuple[int, int]:
    """(rows, cols) of a floor's grid, as :func:`~expertnav.core.worlds.rasterize` sizes it."""
    w, h = params.size
    return max(1, math.ceil(h / resolution - 1e-9)), max(1, math.ceil(w / resolution - 1e-9))


class Floors:
    """The current floor of each of ``num_envs`` envs, written into ``grids`` (slot k: env k).

    ``seed`` (N,) int64: the floor seed of each env (-1 before its first reset); ``worlds`` and
    ``tasks``: env k's floor (a drawn World) and the task of its last reset (None when the reset
    fixed an end)."""

    def __init__(self, params: BuildingParams, num_envs: int):
        self.params = params
        self.grids = GridStack(num_envs, [None] * num_envs, shape=grid_shape(params),
                               env_grid=np.full(num_envs, -1, dtype=np.int64))
        self.seed = np.full(num_envs, -1, dtype=np.int64)
        self.worlds: list[Optional[World]] = [None] * num_envs
        self.tasks: list[Optional[Task]] = [None] * num_envs
        self._samplers: list[Optional[TaskSampler]] = [None] * num_envs

    def _build(self, k: int, seed: int) -> None:
        floor = generate_building(seed, self.params)
        sampler = TaskSampler(floor)
        self.grids.put(k, sampler.grid, sampler.planner.clearance)
        self.grids.maps.env_grid[k] = k
        self.seed[k] = seed
        self.worlds[k], self._samplers[k] = floor, sampler

    def draw(self, k: int, rng: np.random.Generator, goal_distance: tuple[float, float], clearance: float,
             task: bool) -> Optional[Task]:
        """A new floor for env k from ``rng`` (its seed: one integer of it), and with ``task`` a
        task on it (planner-joined; SpawnError when none is found)."""
        self._build(k, int(rng.integers(SEED_RANGE)))
        self.tasks[k] = None
        if task:
            try:
                self.tasks[k] = self._samplers[k].sample(rng, goal_distance=goal_distance, clearance=clearance)
            except RuntimeError as e:
                raise SpawnError(f"floor seed {self.seed[k]}: {e}") from None
        return self.tasks[k]

    def restore(self, seeds: np.ndarray) -> None:
        """Rebuild the floors of floor seeds (N,) (-1: none yet), as a resumed simulator needs."""
        for k, s in enumerate(np.asarray(seeds, dtype=np.int64).tolist()):
            if s >= 0 and s != self.seed[k]:
                self._build(k, int(s))
