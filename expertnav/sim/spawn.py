"""Free-space sampling: mover placement, start poses and goals with clearance and distance range."""

from __future__ import annotations

import math

import numpy as np

from expertnav.sim.geometry import Primitives, clearance
from expertnav.worlds import World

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
            ok &= np.hypot(pts[:, None, 0] - avoid[None, :, 0], pts[:, None, 1] - avoid[None, :, 1]).min(1) >= avoid_dist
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
