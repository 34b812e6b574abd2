"""Occupancy grids in the simulator: the stack of grids the envs' lidar and bodies meet.

A world over a map_server map (``World.grid``) puts its cells under every env; generated floors
(one per env, redrawn at resets) put one grid under each env. :class:`GridStack` holds them as
the kernels read them (:class:`~expertnav.core.sim.kernels.GridMaps`: G grids padded to the
largest, each with its own origin, and the grid of each env) and computes the same for the 'numpy'
backend with the reference cast :func:`~expertnav.core.worlds.grid.cast_grid`.

What a grid does to an env (docs/worlds.md, "The simulator on a map"): its blocked cells (occupied,
and unknown ones and everything off the grid when the grid's ``unknown`` is 'occupied') are walls
of :data:`~expertnav.core.sim.kernels.GRID_HEIGHT` to the lidar, whose scan is the min of the grid
cast and the primitives' cast; the 0.25 m body overlaps the grid where the clearance field
(:func:`~expertnav.core.worlds.grid.clearance_grid`, once per grid) at the cell of its centre is
under the radius; a start, goal or mover needs its clearance there.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from expertnav.core.constants import MAX_RANGE
from expertnav.core.sim import kernels
from expertnav.core.sim.lidar import BEAM_ANGLES, _visible
from expertnav.core.worlds import OccupancyGrid, World, cast_grid, clearance_grid


class GridStack:
    """The grids of a batch of ``num_envs`` envs: ``maps`` (kernels.GridMaps, written in place by
    :meth:`put`) and ``grids`` (the OccupancyGrid in each slot, None for an empty slot).

    ``shape`` (H, W): the padded size of a slot, cells (default: the largest of ``grids``);
    ``env_grid`` (N,) int64: the slot of each env, -1 for none (default: all in slot 0 if there is one).
    """

    def __init__(self, num_envs: int, grids: Sequence[Optional[OccupancyGrid]] = (),
                 shape: Optional[tuple[int, int]] = None, env_grid: Optional[np.ndarray] = None):
        n_slots = len(grids)
        if shape is None:
            shape = (max((g.shape[0] for g in grids if g is not None), default=1),
                     max((g.shape[1] for g in grids if g is not None), default=1))
        h, w = int(shape[0]), int(shape[1])
        if env_grid is None:
            env_grid = np.full(num_envs, 0 if n_slots else -1, dtype=np.int64)
        self.maps = kernels.GridMaps(
            env_grid=np.ascontiguousarray(env_grid, dtype=np.int64),
            blocked=np.zeros((n_slots, h + 2, w + 2), dtype=np.bool_),
            clearance=np.zeros((n_slots, h, w), dtype=np.float32),
            size=np.zeros((n_slots, 2), dtype=np.int64),
            frame=np.zeros((n_slots, 5)),
            outside_blocks=np.zeros(n_slots, dtype=np.bool_))
        self.grids: list[Optional[OccupancyGrid]] = [None] * n_slots
        for k, g in enumerate(grids):
            if g is not None:
                self.put(k, g)

    @classmethod
    def of_world(cls, world: World, num_envs: int) -> "GridStack":
        """The world's map under every env, or no grid."""
        return cls(num_envs, [world.grid] if world.grid is not None else [])

    @property
    def any(self) -> bool:
        """Whether some env has a grid."""
        return bool((self.maps.env_grid >= 0).any())

    def put(self, k: int, grid: OccupancyGrid, clearance: Optional[np.ndarray] = None) -> None:
        """Write ``grid`` into slot k (its clearance field: ``clearance`` (h, w) m, or computed)."""
        m = self.maps
        h, w = grid.shape
        if h + 2 > m.blocked.shape[1] or w + 2 > m.blocked.shape[2]:
            raise ValueError(f"a grid of {h} x {w} cells does not fit the stack's {m.blocked.shape[1] - 2} x "
                             f"{m.blocked.shape[2] - 2}")
        m.blocked[k] = grid.outside_blocks
        m.blocked[k, 1:h + 1, 1:w + 1] = grid.blocked
        # float32, as the stack holds it (a stack of floors is large)
        m.clearance[k, :h, :w] = clearance_grid(grid) if clearance is None else clearance
        m.size[k] = (h, w)
        x0, y0, yaw = grid.origin
        m.frame[k] = (x0, y0, math.cos(yaw), math.sin(yaw), grid.resolution)
        m.outside_blocks[k] = grid.outside_blocks
        self.grids[k] = grid

    def clearance_at(self, idx: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """(K,) the grid clearance (m) at the cells of points xy (K, 2) of envs idx (K,); inf for an
        env without a grid."""
        out = np.full(idx.size, np.inf)
        slots = self.maps.env_grid[idx]
        for k in np.unique(slots[slots >= 0]):
            sel = slots == k
            g = self.grids[k]
            h, w = g.shape
            out[sel] = g.lookup(self.maps.clearance[k, :h, :w], xy[sel], 0.0 if g.outside_blocks else np.inf)
        return out

    def cast(self, idx: np.ndarray, pose: np.ndarray, ranges: np.ndarray, mount_height: float,
             slopes: np.ndarray) -> np.ndarray:
        """``ranges`` (K, B) m of envs idx (K,) at poses (K, 3), lowered to their grid's hits
        (:func:`cast_grid`, the reference of the kernels' DDA; hits the lidar's channels do not see
        on a GRID_HEIGHT wall are dropped)."""
        slots = self.maps.env_grid[idx]
        out = ranges
        for k in np.unique(slots[slots >= 0]):
            sel = slots == k
            d = cast_grid(self.grids[k], pose[sel], BEAM_ANGLES, MAX_RANGE)
            seen = _visible(d, np.full(d.shape, kernels.GRID_HEIGHT), mount_height, slopes) & (d < MAX_RANGE)
            out = out.copy() if out is ranges else out
            out[sel] = np.minimum(out[sel], np.where(seen, d, MAX_RANGE))
        return out
