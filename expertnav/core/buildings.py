"""Navigation tasks on a world with a floor plan (a generated building, or any world): a start pose
and a goal that the global planner joins, the path's length, and what lies on the path.

``sample_task(world, rng)`` (or a :class:`TaskSampler` kept for one world) draws a start in the
spawn regions with ``spawn.clearance`` to every obstacle, a goal at a uniform straight-line
distance in ``goal_distance`` and a uniform bearing from it (also in a region, with the same
clearance), and plans between them (:class:`expertnav.core.planning.GlobalPlanner`: radius 0.25 m,
margin 0.1 m); a pair the planner cannot join is drawn again. The task's **tags** say what lies on
its planned path (a dense copy of it, a point every 5 cm):

- ``doorway``: a point of the path lies in a door's gap (``world.building.doors``);
- ``corridor_corner``: the path turns by more than :data:`CORNER_TURN` (60 deg) at a point inside
  a corridor (``world.building.corridors``) and away from the doors (more than
  :data:`DOOR_ZONE`, 1 m, from a door's gap: turning out of a door is the doorway's): the turn at
  a point is the angle between the chords from 0.5 m before it to it and from it to 0.5 m after it;
- ``narrow_gap``: away from the doors the path passes a place less than :data:`NARROW_WIDTH`
  (0.95 m) wide: twice the largest clearance (the grid's, within a cell) within 0.2 m of a path
  point, so that a path hugging a corner of a wide corridor is not taken for a narrow one, and the
  narrowest corridors (1.0 m) are not narrow gaps either, while a cabinet or a piece of clutter
  that leaves 0.8-0.95 m is;
- ``clutter``: furniture or clutter (any obstacle but a wall or segment) within
  :data:`CLUTTER_DISTANCE` (1 m) of the path;
- ``open_room``: none of these.

Its **category** is the first of its tags in :data:`CATEGORIES` order, the rarest first:
narrow_gap, corridor_corner, doorway, clutter, open_room. A world without a floor plan (``building``) has no doorway or
corridor_corner tasks.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

import numpy as np

from expertnav.core.constants import ROBOT_RADIUS
from expertnav.core.geometry import clearance as exact_clearance
from expertnav.core.geometry import obstacles_to_primitives, point_segment_distance
from expertnav.core.planning import DEFAULT_MARGIN, GlobalPlanner, PlanningError, arc_lengths, resample_path
from expertnav.core.worlds import World, rasterize

#: the first floor seed of the evaluation's held-out buildings (``expertnav evaluate --suite buildings``):
#: the floors a training run generates are drawn from seeds below it
EVAL_FLOOR_SEED0 = 1_000_000_000
CATEGORIES = ("narrow_gap", "corridor_corner", "doorway", "clutter", "open_room")  #: in precedence order
CORNER_TURN = math.radians(60.0)  #: rad: a turn sharper than this inside a corridor is a corridor corner
CORNER_CHORD = 0.5  #: m: the chords before and after a path point whose angle is its turn
NARROW_WIDTH = 0.95  #: m: a passage narrower than this (away from the doors) is a narrow gap
NARROW_REACH = 0.2  #: m: how far from a path point the passage's widest clearance is looked for
DOOR_ZONE = 1.0  #: m around a door's gap where the narrow-gap and corner rules are not applied
CLUTTER_DISTANCE = 1.0  #: m from the path within which furniture or clutter makes a clutter task
_DENSE = 0.05  #: m between the path points the rules look at


@dataclasses.dataclass(frozen=True, eq=False)
class Task:
    """A start pose (x, y, yaw), a goal (x, y), the planned path (K, 2) between them, its length
    (m), its category and its tags (module docstring)."""

    start: tuple[float, float, float]
    goal: tuple[float, float]
    path: np.ndarray
    length: float
    category: str
    tags: frozenset[str]


def _inside(points: np.ndarray, rects: np.ndarray, pad: float = 0.0) -> np.ndarray:
    """(P, R) bool: points (P, 2) inside rectangles (R, 4) grown by ``pad``."""
    x, y = points[:, 0, None], points[:, 1, None]
    return ((x >= rects[:, 0] - pad) & (x <= rects[:, 2] + pad) & (y >= rects[:, 1] - pad) & (y <= rects[:, 3] + pad))


class TaskSampler:
    """Tasks on one world: the grid, the planner and the geometry the rules read, built once."""

    def __init__(self, world: World, resolution: float = 0.05, radius: float = ROBOT_RADIUS,
                 margin: float = DEFAULT_MARGIN):
        self.world = world
        self.grid = rasterize(world, resolution)
        self.planner = GlobalPlanner(self.grid, radius=radius, margin=margin)
        self.prims = obstacles_to_primitives(world.obstacles)
        self.furniture = obstacles_to_primitives([o for o in world.obstacles if o.type not in ("wall", "segment")])
        self.regions = np.asarray(world.regions, dtype=np.float64).reshape(-1, 4)
        area = (self.regions[:, 2] - self.regions[:, 0]) * (self.regions[:, 3] - self.regions[:, 1])
        self.region_p = area / area.sum()
        b = world.building
        self.doors = np.asarray(b.doors if b else (), dtype=np.float64).reshape(-1, 4)
        self.corridors = np.asarray(b.corridors if b else (), dtype=np.float64).reshape(-1, 4)
        n = int(math.ceil(NARROW_REACH / resolution))
        dr, dc = np.mgrid[-n:n + 1, -n:n + 1]
        keep = dr ** 2 + dc ** 2 <= (NARROW_REACH / resolution) ** 2
        self._disc = np.stack([dr[keep], dc[keep]], axis=1)  # cell offsets within NARROW_REACH
        self.unplannable = 0  #: start-goal pairs drawn that the planner could not join (none on a generated floor)

    # ------------------------------------------------------------------ sampling
    def _points(self, rng: np.random.Generator, n: int) -> np.ndarray:
        r = self.regions[rng.choice(len(self.regions), size=n, p=self.region_p)]
        return r[:, :2] + rng.random((n, 2)) * (r[:, 2:] - r[:, :2])

    def _clear(self, pts: np.ndarray, clear: float) -> np.ndarray:
        """In a region and ``clear`` m from every obstacle: the grid's clearance (a cell's slack
        kept) for the many, the exact geometry's for those that pass."""
        ok = _inside(pts, self.regions).any(axis=1)
        ok &= self.grid.lookup(self.planner.clearance, pts, 0.0) >= clear
        idx = np.flatnonzero(ok)
        if idx.size:
            ok[idx] = exact_clearance(pts[idx], self.prims) >= clear
        return ok

    def sample(self, rng: np.random.Generator, goal_distance: Optional[tuple[float, float]] = None,
               clearance: Optional[float] = None, category: Optional[str] = None,
               max_length: Optional[float] = None, max_tries: int = 200) -> Task:
        """One task (module docstring). ``goal_distance`` and ``clearance``: the world's spawn
        rules unless given; ``category``: draw again until the task is of it; ``max_length`` (m):
        draw again while the path is longer (a goal behind a wall can be far round). RuntimeError
        after ``max_tries`` starts without a task."""
        lo, hi = goal_distance if goal_distance is not None else self.world.spawn.goal_distance
        clear = self.world.spawn.clearance if clearance is None else float(clearance)
        if category is not None and category not in CATEGORIES:
            raise ValueError(f"category: expected one of {list(CATEGORIES)}, got {category!r}")
        for _ in range(max_tries):
            starts = self._points(rng, 16)
            ok = np.flatnonzero(self._clear(starts, clear))
            if not ok.size:
                continue
            s = starts[ok[0]]
            d = lo + (hi - lo) * rng.random(32)
            a = rng.uniform(-math.pi, math.pi, 32)
            goals = s + np.stack([d * np.cos(a), d * np.sin(a)], axis=1)
            good = np.flatnonzero(self._clear(goals, clear))
            if not good.size:
                continue
            g = goals[good[0]]
            try:
                path = self.planner.plan(s, g)
            except PlanningError:
                self.unplannable += 1
                continue
            yaw = float(rng.uniform(-math.pi, math.pi))
            length = float(arc_lengths(path)[-1])
            if max_length is not None and length > max_length:
                continue
            kind, tags = self.categorize(path)
            if category is not None and kind != category:
                continue
            return Task(start=(float(s[0]), float(s[1]), yaw), goal=(float(g[0]), float(g[1])), path=path,
                        length=length, category=kind, tags=tags)
        raise RuntimeError(f"{self.world.name}: no task found in {max_tries} tries (goal distance {lo:g}-{hi:g} m, "
                           f"clearance {clear:g} m{f', category {category}' if category else ''}"
                           f"{f', path at most {max_length:g} m' if max_length is not None else ''})")

    # ------------------------------------------------------------------ the rules
    def categorize(self, path) -> tuple[str, frozenset[str]]:
        """(category, tags) of a path (K, 2) by the rules of the module docstring."""
        p = resample_path(np.asarray(path, dtype=np.float64), _DENSE)
        tags = set()
        near_door = np.zeros(len(p), dtype=bool)
        if len(self.doors):
            if _inside(p, self.doors).any():
                tags.add("doorway")
            near_door = _inside(p, self.doors, DOOR_ZONE).any(axis=1)
        if len(self.corridors) and self._turns_in_corridor(p, near_door):
            tags.add("corridor_corner")
        if self._narrow(p[~near_door]):
            tags.add("narrow_gap")
        if self._near_furniture(p):
            tags.add("clutter")
        category = next((c for c in CATEGORIES if c in tags), "open_room")
        return category, frozenset(tags) if tags else frozenset({"open_room"})

    def _turns_in_corridor(self, p: np.ndarray, near_door: np.ndarray) -> bool:
        s = arc_lengths(p)
        inner = np.flatnonzero((s >= CORNER_CHORD) & (s <= s[-1] - CORNER_CHORD) & ~near_door)
        if not inner.size:
            return False
        before = np.searchsorted(s, s[inner] - CORNER_CHORD, side="right") - 1
        after = np.searchsorted(s, s[inner] + CORNER_CHORD, side="left")
        u, v = p[inner] - p[before], p[after] - p[inner]
        cos = (u * v).sum(axis=1) / np.maximum(np.hypot(*u.T) * np.hypot(*v.T), 1e-12)
        sharp = inner[cos < math.cos(CORNER_TURN)]
        return bool(sharp.size and _inside(p[sharp], self.corridors).any())

    def _narrow(self, p: np.ndarray) -> bool:
        if not len(p):
            return False
        g = self.grid
        cells = g.world_to_cell(p)[:, None, :] + self._disc[None, :, :]
        h, w = g.shape
        widest = self.planner.clearance[np.clip(cells[..., 0], 0, h - 1), np.clip(cells[..., 1], 0, w - 1)].max(axis=1)
        return bool((2.0 * widest < NARROW_WIDTH).any())

    def _near_furniture(self, p: np.ndarray) -> bool:
        f = self.furniture
        lo, hi = p.min(axis=0) - CLUTTER_DISTANCE, p.max(axis=0) + CLUTTER_DISTANCE
        if f.segs.shape[0]:
            s = f.segs
            keep = ((np.maximum(s[:, 0], s[:, 2]) >= lo[0]) & (np.minimum(s[:, 0], s[:, 2]) <= hi[0]) &
                    (np.maximum(s[:, 1], s[:, 3]) >= lo[1]) & (np.minimum(s[:, 1], s[:, 3]) <= hi[1]))
            if keep.any() and point_segment_distance(p, s[keep]).min() < CLUTTER_DISTANCE:
                return True
        if f.circles.shape[0]:
            c = f.circles
            d = np.hypot(p[:, None, 0] - c[None, :, 0], p[:, None, 1] - c[None, :, 1]) - c[None, :, 2]
            if d.min() < CLUTTER_DISTANCE:
                return True
        return False


_SAMPLERS: dict[int, tuple[World, TaskSampler]] = {}  #: the samplers of the last few worlds, by identity


def sample_task(world: World, rng: np.random.Generator, goal_distance: Optional[tuple[float, float]] = None,
                clearance: Optional[float] = None, **kw) -> Task:
    """One task on ``world`` (module docstring): ``TaskSampler(world).sample(rng, goal_distance,
    clearance, **kw)``, the sampler kept for the last 4 worlds passed (by identity)."""
    entry = _SAMPLERS.get(id(world))
    if entry is None or entry[0] is not world:
        if len(_SAMPLERS) >= 4:
            _SAMPLERS.pop(next(iter(_SAMPLERS)))
        entry = _SAMPLERS[id(world)] = (world, TaskSampler(world))
    return entry[1].sample(rng, goal_distance, clearance, **kw)
