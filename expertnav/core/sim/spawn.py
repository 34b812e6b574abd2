"""Free-space sampling: mover placement, start poses and goals with clearance and distance range.

The constraints of a reset, as :func:`sample_free` and :func:`sample_start_goal` state them:
a point is drawn uniformly in the spawn regions (a region chosen by area); a mover needs
clearance ``r + 0.3`` m from the static obstacles (r: the radius of the disc covering it) and
``2 r + 0.8`` m between its centre and every mover placed before it; a start needs
``spawn.clearance`` from every obstacle (movers included); a goal is drawn at a distance
uniform in ``goal_distance`` and a uniform bearing from the start and needs to lie in a region
with the same clearance (else another goal, and after 128 goals another start).

With one end fixed (``BatchSim.reset(start=...)`` without a goal, or a world with only ``start:``;
symmetrically for a fixed goal) only the other end is drawn, at a distance uniform in
``goal_distance`` and a uniform bearing from the fixed one, in a region and with the same
clearance (up to 25600 candidates). With a fixed start or goal, a mover also keeps ``r`` plus
``spawn.clearance`` between its centre and each fixed point.

On an env over an occupancy grid (a map world, or a generated floor per reset) a start, goal or
mover also needs its clearance from the grid's blocked cells, read off the grid's clearance field
at its cell (:mod:`expertnav.core.sim.maps`); only the compiled sampler applies that rule.

``BatchSim`` resets with the compiled :func:`expertnav.core.sim.kernels.spawn`, which draws by those
rules from one buffer of uniforms of the env's generator and decides clearance from the cached
:class:`SpawnGrid` where the grid is conclusive, exactly elsewhere; the functions here are the
NumPy statement of the rules (and what a caller without a ``BatchSim`` can use).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from expertnav.core.geometry import Primitives, clearance
from expertnav.core.worlds import World

_BATCH = 128  # candidates drawn at once
_TRIES = 200  # batches before giving up


class SpawnError(RuntimeError):
    """No free place satisfies the constraints (world too crowded or ranges impossible)."""


def _in_regions(world: World, rng: np.random.Generator, n: int) -> np.ndarray:
    regions = np.asarray(world.regions)
    area = (regions[:, 2] - regions[:, 0]) * (regions[:, 3] - regions[:, 1])
    k = rng.choice(len(regions), size=n, p=area / area.sum())
    r = regions[k]
    return np.stack([rng.uniform(r[:, 0], r[:, 2]), rng.uniform(r[:, 1], r[:, 3])], axis=1)


def _inside_regions(world: World, pts: np.ndarray) -> np.ndarray:
    regions = np.asarray(world.regions)
    x, y = pts[:, None, 0], pts[:, None, 1]
    return ((x >= regions[:, 0]) & (x <= regions[:, 2]) & (y >= regions[:, 1]) & (y <= regions[:, 3])).any(axis=1)


def sample_free(world: World, prims: Primitives, rng: np.random.Generator, clear: float,
                avoid: np.ndarray | None = None, avoid_dist: float = 0.0) -> np.ndarray:
    """One point (2,) in the spawn regions with ``clear`` m to every obstacle and ``avoid_dist``
    m to every point of ``avoid`` (K, 2)."""
    for _ in range(_TRIES):
        pts = _in_regions(world, rng, _BATCH)
        ok = clearance(pts, prims) >= clear
        if avoid is not None and len(avoid):
            d = np.hypot(pts[:, None, 0] - avoid[None, :, 0], pts[:, None, 1] - avoid[None, :, 1])
            ok &= d.min(1) >= avoid_dist
        idx = np.flatnonzero(ok)
        if idx.size:
            return pts[idx[0]]
    raise SpawnError(f"{world.source}: no free place with clearance {clear} m after {_TRIES * _BATCH} tries")


def sample_start_goal(world: World, prims: Primitives, rng: np.random.Generator,
                      goal_distance: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """A start pose [x, y, yaw] and a goal [x, y] at a distance within ``goal_distance``."""
    clear = world.spawn.clearance
    dmin, dmax = goal_distance
    for _ in range(_TRIES):
        start = sample_free(world, prims, rng, clear)
        r = rng.uniform(dmin, dmax, _BATCH)
        a = rng.uniform(-math.pi, math.pi, _BATCH)
        goals = start[None, :] + np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
        ok = _inside_regions(world, goals)
        ok[ok] = clearance(goals[ok], prims) >= clear
        idx = np.flatnonzero(ok)
        if idx.size:
            yaw = rng.uniform(-math.pi, math.pi)
            return np.array([start[0], start[1], yaw]), goals[idx[0]]
    raise SpawnError(f"{world.source}: no start/goal pair {dmin}-{dmax} m apart with clearance {clear} m")


# ---------------------------------------------------------------------------------------------
# precomputed static clearance for the compiled sampler (expertnav.core.sim.kernels.spawn)

GRID_CELL = 0.05  #: m, side of a clearance-grid cell (coarser for very large spawn areas)
_GRID_MAX_CELLS = 400_000
_GRIDS: dict = {}


@dataclasses.dataclass(frozen=True)
class SpawnGrid:
    """Static clearance at the centres of square cells covering the spawn regions.

    ``grid[iy, ix]`` is the clearance (:func:`~expertnav.core.geometry.clearance`) of the centre of
    the cell [x0 + ix h, x0 + (ix + 1) h] x [y0 + iy h, y0 + (iy + 1) h]. Clearance is 1-Lipschitz,
    so any point p of a cell has clearance within ``margin`` (h / sqrt(2), plus rounding slack) of
    ``grid``: ``grid - margin >= T`` proves clearance(p) >= T, ``grid + margin < T`` disproves it,
    and only points in between need the exact distance."""

    grid: np.ndarray
    x0: float
    y0: float
    h: float
    margin: float
    regions: np.ndarray  #: (R, 4) [xmin, ymin, xmax, ymax]
    cdf: np.ndarray  #: (R,) cumulative area share of the regions (rng.choice's)


def spawn_grid(world: World, static: Primitives) -> SpawnGrid:
    """The (cached, per static map and regions) :class:`SpawnGrid` of a world."""
    regions = np.asarray(world.regions, dtype=np.float64).reshape(-1, 4)
    key = (static.segs.tobytes(), static.shape.tobytes(), static.circles.tobytes(), regions.tobytes())
    got = _GRIDS.get(key)
    if got is not None:
        return got
    from expertnav.core.sim import kernels

    x0, y0 = float(regions[:, 0].min()), float(regions[:, 1].min())
    w, hgt = float(regions[:, 2].max()) - x0, float(regions[:, 3].max()) - y0
    h = max(GRID_CELL, math.sqrt(max(w * hgt, 1e-12) / _GRID_MAX_CELLS))
    nx, ny = max(1, int(math.ceil(w / h))), max(1, int(math.ceil(hgt / h)))
    if kernels.numba is not None:
        static_map = kernels.StaticMap(static.segs, static.shape, static.n_shapes, static.circles)
        grid = kernels.static_clearance_grid(static_map, x0, y0, nx, ny, h)
    else:  # pragma: no cover
        xs, ys = x0 + (np.arange(nx) + 0.5) * h, y0 + (np.arange(ny) + 0.5) * h
        pts = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
        grid = np.concatenate([clearance(pts[i:i + 4096], static) for i in range(0, len(pts), 4096)]).reshape(ny, nx)
    area = (regions[:, 2] - regions[:, 0]) * (regions[:, 3] - regions[:, 1])
    cdf = np.cumsum(area / area.sum())
    cdf /= cdf[-1]
    grid.setflags(write=False)
    out = SpawnGrid(grid=grid, x0=x0, y0=y0, h=h, margin=h * math.sqrt(0.5) + 1e-9, regions=regions, cdf=cdf)
    _GRIDS[key] = out
    return out
