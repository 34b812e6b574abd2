"""Generated building floors: rooms, corridors, doorways, furniture and clutter, from a seed.

:func:`draw_floor` (behind :func:`expertnav.core.worlds.generate_building`) draws one floor of
``BuildingParams.size`` as ordinary obstacles (``wall`` and ``box`` / ``circle`` obstacles, so the
simulator runs it as any world file), spawn regions over its free floor and the floor plan
(:class:`Building`: rooms, corridors and doors) that task categories read. The steps:

1. **Partition** (a recursive binary space partition): a part of the floor longer than
   ``max_room`` on a side is cut across its longer side, at a uniform place that leaves both
   halves at least ``min_room``; a part no longer than that stays one room with chance
   ``keep_room``. A cut of a part of at least ``corridor_area`` m2 leaves, with chance
   ``corridor_prob``, a corridor between the halves (``corridor_width`` wide between the wall
   faces) that runs the part's whole length: a spine first, then branches from it, which end in
   T-junctions, corners and dead ends where they meet the outer wall or a room.
2. **Doors** (a spanning tree): the rooms and corridors are the nodes of a graph whose edges are
   the walls they share (corridors that meet over the narrowest corridor's width are open to
   each other; where they meet over less, the contact is walled). Kruskal's algorithm over
   these walls in a random order, those onto a corridor first, cuts a door (``door_width``
   jamb to jamb, at least 0.1 m from the corner) into each wall of the spanning tree, so every
   room is reachable; each other wall long enough gets a door with chance ``extra_door_prob``
   (loops). The walls are the rooms' sides less the doors, ``wall_thickness`` thick, centred on
   the sides, each end that meets another wall lengthened by half a thickness to close the corner.
3. **Furniture and clutter**: a grid of pillars in some halls, shelves flush against the walls,
   tables, cabinets along corridors, and small boxes and cylinders (clutter) everywhere, all at least
   :data:`MIN_HEIGHT` tall so that the 2-D lidar (0.3 m above the floor) sees them. A piece is
   placed only where it keeps ``min_gap`` from every obstacle it does not stand flush against and
   stays out of the 1 m in front of each door and corridor junction (so that nothing flush against
   the walls each side of a gap closes it); a shelf touches one wall or a corner. Each piece
   is then an island (or a bump on a wall) that a robot can drive around, so the floor stays one
   connected free space.
4. **Check** (:func:`_check`): the free space for a robot of radius 0.25 m plus
   :data:`CHECK_MARGIN` is labelled, 8-connected, on 5 cm cells, each wall and piece grown by
   that radius exactly; where it is in more than one piece, the furniture of the rooms and
   corridors that hold the stray parts is taken out (``Floor.repaired``; so far never needed).
   :func:`free_components` is the same check on the grid the planner sees (``rasterize`` and the
   clearance field), independent of the generator's own shapes: ``tests/core/test_generated_worlds.py``
   and ``benchmarks/bench_buildings.py`` run both.

All lengths are whole millimetres while the floor is drawn, and the random numbers are uniform
doubles of one ``numpy.random.Generator`` (PCG64) turned into integers by multiplication and
``floor``: the same seed gives the same floor on every platform.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

import numpy as np

from expertnav.core.constants import ROBOT_RADIUS
from expertnav.core.shapes import Obstacle
from expertnav.core.worlds.grid import DEFAULT_RESOLUTION, OccupancyGrid, clearance_grid, obstacle_mask

MIN_HEIGHT = 0.5  #: m: the least height of a generated obstacle (the 2-D lidar is mounted at 0.3 m)
CHECK_MARGIN = 0.1  #: m beyond the robot radius that the free space is checked connected with (the planner's margin)
#: m: the least door, corridor or gap width accepted: the checked robot's width and two 5 cm cells, so that
#: the free space is one piece on the planner's grid too (whose faces are within half a cell)
MIN_PASSAGE = 2 * (ROBOT_RADIUS + CHECK_MARGIN) + 0.1
_Q = 50  #: mm: the step of room, corridor and door sizes (the floor plan is on a 5 cm grid)
_JAMB = 100  #: mm of wall at least beside a door, so that it does not open into a corner
_DOOR_KEEP = (300, 1000)  #: mm kept free of furniture beside a door or junction (along the wall) and in front of it

Rect = tuple[float, float, float, float]  #: (xmin, ymin, xmax, ymax), m


@dataclasses.dataclass(frozen=True)
class BuildingParams:
    """What :func:`expertnav.core.worlds.generate_building` draws. Lengths in m, chances in [0, 1]."""

    size: tuple[float, float] = (30.0, 30.0)
    """Floor extent ``[W, H]``: the map spans [0, W] x [0, H], with the outer walls along its edges."""
    min_room: float = 2.5
    """Least side of a room, between its walls' centre lines."""
    max_room: float = 8.0
    """A part of the floor longer than this on a side is always cut again (at least ``2 * min_room``)."""
    keep_room: float = 0.5
    """Chance that a part no longer than ``max_room`` stays one room instead of being cut again."""
    corridor_area: float = 60.0
    """m2: only a part at least this large can get a corridor along its cut."""
    corridor_prob: float = 0.6
    """Chance that the cut of such a part leaves a corridor between its halves."""
    corridor_width: tuple[float, float] = (1.0, 2.5)
    """Free width of a corridor, wall face to wall face, drawn uniformly in 5 cm steps."""
    door_width: tuple[float, float] = (0.8, 1.2)
    """Free width of a doorway, jamb to jamb, drawn uniformly in 5 cm steps (less where the wall is short)."""
    extra_door_prob: float = 0.25
    """Chance of a door in a wall the spanning tree left shut: loops through the floor."""
    wall_thickness: float = 0.15
    """Thickness of every wall, outer ones included."""
    wall_height: float = 2.0
    """Height of the walls and pillars."""
    pillar_prob: float = 0.5
    """Chance that a room of at least ``hall_area`` m2 (and 6 m on both sides) gets a grid of pillars."""
    hall_area: float = 40.0
    """m2 of free floor from which a room counts as a hall (pillars)."""
    furniture_density: float = 0.03
    """Tables (0.8-1.8 x 0.6-1.0 m, 0.7-0.8 m tall) tried per m2 of room floor (each placed where it fits)."""
    shelf_density: float = 0.08
    """Shelves (0.8-2.0 x 0.35-0.6 m, 0.9-2.0 m tall) flush against a room's walls, and cabinets (0.3-0.6 m
    deep) against a corridor's long sides, tried per m of that wall."""
    clutter_density: float = 0.04
    """Small boxes (0.2-0.5 m; flush against a wall or turned anyhow) and cylinders (radius 0.1-0.25 m) tried
    per m2 of floor, rooms and corridors."""
    clutter_height: tuple[float, float] = (0.5, 1.0)
    """Height of clutter; at least :data:`MIN_HEIGHT`, so that the 2-D lidar sees it."""
    min_gap: float = 0.8
    """Least gap between a piece of furniture and any obstacle it does not stand flush against."""
    goal_distance: tuple[float, float] = (1.5, 6.0)
    """The world's ``spawn.goal_distance``: [min, max] straight-line start-goal distance."""
    spawn_clearance: float = 0.5
    """The world's ``spawn.clearance``: least distance from a start or goal to every obstacle."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(f.default, tuple):  # size [W, H]; the others ranges [min, max]
                v = tuple(float(x) for x in v)
                if len(v) != 2 or not all(math.isfinite(x) and x >= 0 for x in v):
                    raise ValueError(f"{f.name}: expected two numbers >= 0, got {list(v)}")
                if f.name != "size" and v[0] > v[1]:
                    raise ValueError(f"{f.name}: expected [min, max] with min <= max, got {list(v)}")
            else:
                v = float(v)
                if not math.isfinite(v) or v < 0:
                    raise ValueError(f"{f.name}: expected a number >= 0, got {v!r}")
            object.__setattr__(self, f.name, v)
        checks = [
            ("size", min(self.size) >= self.min_room and max(self.size) <= 200.0,
             f"both sides in [min_room, 200] m (min_room {self.min_room:g})"),
            ("min_room", self.min_room >= MIN_PASSAGE + self.wall_thickness, "at least MIN_PASSAGE + wall_thickness"),
            ("max_room", self.max_room >= 2 * self.min_room, "at least 2 * min_room"),
            ("corridor_width", self.corridor_width[0] >= MIN_PASSAGE, f"min at least {MIN_PASSAGE:g} m"),
            ("door_width", self.door_width[0] >= MIN_PASSAGE, f"min at least {MIN_PASSAGE:g} m"),
            ("door_width", self.door_width[0] <= self.corridor_width[0] - 2 * _JAMB / 1000 + 1e-9,
             "min no more than the narrowest corridor less 0.2 m (a door with 0.1 m of wall each side "
             "fits the end of every corridor)"),
            ("min_gap", self.min_gap >= MIN_PASSAGE, f"at least {MIN_PASSAGE:g} m"),
            ("wall_thickness", 0 < self.wall_thickness <= 0.5, "in (0, 0.5] m"),
            ("wall_height", self.wall_height >= MIN_HEIGHT, f"at least {MIN_HEIGHT} m"),
            ("clutter_height", self.clutter_height[0] >= MIN_HEIGHT, f"min at least {MIN_HEIGHT} m (the 2-D lidar)"),
            ("goal_distance", self.goal_distance[1] > 0, "max > 0"),
        ] + [(n, getattr(self, n) <= 1, "a chance in [0, 1]")
             for n in ("keep_room", "corridor_prob", "extra_door_prob", "pillar_prob")]
        for name, ok, what in checks:
            if not ok:
                raise ValueError(f"{name}: expected {what}, got {getattr(self, name)!r}")


@dataclasses.dataclass(frozen=True)
class Building:
    """The floor plan behind a world's walls, as task categories read it (``building:`` in a
    world file). Each entry is a rectangle (xmin, ymin, xmax, ymax), m: a room or a corridor
    between its walls' centre lines, a door's gap jamb to jamb along its wall and the wall's
    thickness across."""

    rooms: tuple[Rect, ...] = ()
    corridors: tuple[Rect, ...] = ()
    doors: tuple[Rect, ...] = ()


@dataclasses.dataclass(frozen=True)
class Floor:
    """What :func:`draw_floor` returns: the obstacles (outer walls first, then the inner walls,
    then furniture and clutter), the spawn regions (each room's and corridor's floor inside its
    walls) and the floor plan."""

    size: tuple[float, float]
    obstacles: tuple[Obstacle, ...]
    regions: tuple[Rect, ...]
    building: Building
    repaired: int = 0  #: rooms and corridors whose furniture the check took out (0 so far)


class _Stream:
    """Uniform doubles of one numpy Generator, drawn in blocks (a draw costs a list index, not a
    numpy call); integers are made from them by multiplication and floor only (exact in IEEE
    arithmetic), so that a seed draws the same floor everywhere."""

    def __init__(self, seed: int):
        self._rng = np.random.default_rng(seed)
        self._buf: list[float] = []
        self._i = 0

    def u(self) -> float:
        if self._i == len(self._buf):
            self._buf, self._i = self._rng.random(512).tolist(), 0
        self._i += 1
        return self._buf[self._i - 1]

    def chance(self, p: float) -> bool:
        return self.u() < p

    def int(self, lo: int, hi: int) -> int:
        """Uniform in lo..hi (both included; lo when hi < lo)."""
        return lo + min(int(self.u() * (hi - lo + 1)), hi - lo) if hi > lo else lo

    def step(self, lo: int, hi: int, q: int) -> int:
        """Uniform among lo, lo + q, ... <= hi."""
        return lo + q * self.int(0, (hi - lo) // q)

    def count(self, mean: float) -> int:
        """floor(mean), plus one with chance frac(mean)."""
        n = int(mean)
        return n + (1 if self.u() < mean - n else 0)


def _mm(x: float) -> int:
    return int(round(x * 1000.0))


def _m(v: int | float) -> float:
    return v / 1000.0


# ---------------------------------------------------------------------------------------------
# 1. partition


def _partition(s: _Stream, p: BuildingParams, W: int, H: int, t: int) -> list[tuple[str, tuple[int, int, int, int]]]:
    """Rooms and corridors ('room' | 'corridor', (x0, y0, x1, y1) mm) tiling [0, W] x [0, H]."""
    min_room, max_room = _mm(p.min_room), _mm(p.max_room)
    cw_lo, cw_hi = _mm(p.corridor_width[0]), _mm(p.corridor_width[1])
    corridor_area = p.corridor_area * 1e6
    cells, stack = [], [(0, 0, W, H)]
    while stack:
        x0, y0, x1, y1 = rect = stack.pop()
        w, h = x1 - x0, y1 - y0
        longest = max(w, h)
        if longest < 2 * min_room or (longest <= max_room and s.chance(p.keep_room)):
            cells.append(("room", rect))
            continue
        across_x = w > h or (w == h and s.chance(0.5))  # cut across the longer side
        lo, hi = (x0, x1) if across_x else (y0, y1)
        strip = 0
        if w * h >= corridor_area and s.chance(p.corridor_prob):
            strip = s.step(cw_lo, cw_hi, _Q) + t  # centre line to centre line: the free width plus a wall
            if hi - lo < 2 * min_room + strip:
                strip = 0
        a = s.step(lo + min_room, hi - min_room - strip, _Q)
        b = a + strip
        if across_x:
            stack += [(x0, y0, a, y1), (b, y0, x1, y1)]
            if strip:
                cells.append(("corridor", (a, y0, b, y1)))
        else:
            stack += [(x0, y0, x1, a), (x0, b, x1, y1)]
            if strip:
                cells.append(("corridor", (x0, a, x1, b)))
    return cells


def _shared_sides(rects: list[tuple[int, int, int, int]]) -> list[tuple[int, int, int, int, int, int]]:
    """(i, j, axis, c, lo, hi): cells i and j share the side from lo to hi on the line x = c
    (axis 0) or y = c (axis 1), i below / left of it."""
    out = []
    for axis in (0, 1):
        ending: dict[int, list[int]] = {}
        for i, r in enumerate(rects):
            ending.setdefault(r[2 + axis], []).append(i)
        a = 1 - axis
        for j, rj in enumerate(rects):
            for i in ending.get(rj[axis], ()):
                ri = rects[i]
                lo, hi = max(ri[a], rj[a]), min(ri[a + 2], rj[a + 2])
                if hi > lo:
                    out.append((i, j, axis, rj[axis], lo, hi))
    return out


# ---------------------------------------------------------------------------------------------
# 2. doors and walls


def _open(kinds: list[str], side: tuple, t: int, width: int) -> bool:
    """Whether a shared side is left open: two corridors meeting over at least ``width`` mm (the
    narrowest corridor's) between the walls (a shorter contact, where corridors meet offset, is walled)."""
    i, j, _, _, lo, hi = side
    return kinds[i] == kinds[j] == "corridor" and hi - lo - t >= width


def _doors(s: _Stream, p: BuildingParams, kinds: list[str], sides: list, t: int) -> list[tuple[int, int, int, int]]:
    """(axis, c, lo, hi) of each door: a spanning tree of the walls (those onto a corridor first)
    plus extra doors with chance ``extra_door_prob``."""
    parent = list(range(len(kinds)))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    d_lo, d_hi = _mm(p.door_width[0]), _mm(p.door_width[1])
    candidates = []
    for side in sides:
        i, j, axis, c, lo, hi = side
        if _open(kinds, side, t, _mm(p.corridor_width[0])):
            parent[find(i)] = find(j)
        elif "room" in (kinds[i], kinds[j]) and hi - lo - t - 2 * _JAMB >= d_lo:
            candidates.append((s.u() + (0.0 if "corridor" in (kinds[i], kinds[j]) else 1.0), i, j, axis, c, lo, hi))
    doors = []
    for _, i, j, axis, c, lo, hi in sorted(candidates):
        ri, rj = find(i), find(j)
        if ri != rj:
            parent[ri] = rj
        elif not s.chance(p.extra_door_prob):
            continue
        width = s.step(d_lo, min(d_hi, hi - lo - t - 2 * _JAMB), _Q)
        start = s.step(lo + t // 2 + _JAMB, hi - t // 2 - _JAMB - width, 10)
        doors.append((axis, c, start, start + width))
    if len({find(i) for i in range(len(kinds))}) != 1:  # the partition's cells always share a wall long enough
        raise AssertionError("generated floor: the rooms are not connected (a bug in the partition)")
    return doors


def _subtract(intervals: list[tuple[int, int]], holes: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """The union of ``intervals`` less ``holes``, as sorted disjoint intervals."""
    merged: list[list[int]] = []
    for lo, hi in sorted(intervals):
        if merged and lo <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], hi)
        else:
            merged.append([lo, hi])
    out = []
    for lo, hi in merged:
        for a, b in sorted(holes):
            if b <= lo or a >= hi:
                continue
            if a > lo:
                out.append((lo, a))
            lo = max(lo, b)
        if hi > lo:
            out.append((lo, hi))
    return out


def _walls(p: BuildingParams, kinds: list[str], sides: list, doors: list, W: int, H: int, t: int
           ) -> list[tuple[int, int, int, int]]:
    """(axis, c, lo, hi) of each inner wall piece, mm: the shared sides (but the open ones) less
    the doors, an end that meets a wall running across lengthened by half a thickness."""
    lines: dict[tuple[int, int], list[tuple[int, int]]] = {}
    for side in sides:
        if not _open(kinds, side, t, _mm(p.corridor_width[0])):
            lines.setdefault(side[2:4], []).append(side[4:])
    holes: dict[tuple[int, int], list[tuple[int, int]]] = {}
    for axis, c, lo, hi in doors:
        holes.setdefault((axis, c), []).append((lo, hi))
    pieces = {key: _subtract(iv, holes.get(key, [])) for key, iv in lines.items()}
    extent = (H, W)  # the outer walls a piece on a line of each axis runs into at 0 and at extent

    def meets_wall(axis: int, at: int, c: int) -> bool:
        """Whether the end ``at`` of a piece on line ``c`` of ``axis`` touches a wall running across."""
        if at in (0, extent[axis]):
            return True
        return any(lo <= c <= hi for lo, hi in pieces.get((1 - axis, at), ()))

    h = t // 2
    out = []
    for (axis, c), ivs in sorted(pieces.items()):
        for lo, hi in ivs:
            out.append((axis, c, lo - h * meets_wall(axis, lo, c), hi + h * meets_wall(axis, hi, c)))
    return out


# ---------------------------------------------------------------------------------------------
# 3. furniture and clutter (rectangles (x0, y0, x1, y1) and circles (cx, cy, r), mm)


def _rect_gap2(a, b) -> tuple[int, bool]:
    """Squared gap between two rectangles and whether they overlap (share area)."""
    dx = max(b[0] - a[2], a[0] - b[2], 0)
    dy = max(b[1] - a[3], a[1] - b[3], 0)
    overlap = a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]
    return dx * dx + dy * dy, overlap


def _point_rect2(x: int, y: int, r) -> int:
    dx = max(r[0] - x, 0, x - r[2])
    dy = max(r[1] - y, 0, y - r[3])
    return dx * dx + dy * dy


class _Room:
    """The obstacles near one room or corridor that a new piece is checked against."""

    def __init__(self, free, walls, keep_out, items, gap: int):
        self.free, self.gap = free, gap
        x0, y0, x1, y1 = free[0] - gap, free[1] - gap, free[2] + gap, free[3] + gap
        self.walls = [w for w in walls if w[0] < x1 and x0 < w[2] and w[1] < y1 and y0 < w[3]]
        self.keep_out = [k for k in keep_out if k[0] < x1 and x0 < k[2] and k[1] < y1 and y0 < k[3]]
        self.items = [it for it in items for b in (_bbox(it),) if b[0] < x1 and x0 < b[2] and b[1] < y1 and y0 < b[3]]
        self.placed: list = []  #: the pieces placed here (rectangles and discs, mm)

    def add(self, it) -> None:
        self.items.append(it)
        self.placed.append(it)

    def rect_fits(self, r) -> bool:
        """Inside the floor; flush against walls or ``gap`` from them; clear of the doors; ``gap``
        from every other piece."""
        x0, y0, x1, y1 = r
        f, g = self.free, self.gap
        if x0 < f[0] or y0 < f[1] or x1 > f[2] or y1 > f[3]:
            return False
        for w in self.walls:
            dx = w[0] - x1 if w[0] > x1 else (x0 - w[2] if x0 > w[2] else 0)
            dy = w[1] - y1 if w[1] > y1 else (y0 - w[3] if y0 > w[3] else 0)
            if dx >= g or dy >= g:
                continue
            if dx == 0 and dy == 0:  # touching (flush: allowed) or overlapping
                if w[0] < x1 and x0 < w[2] and w[1] < y1 and y0 < w[3]:
                    return False
            elif dx * dx + dy * dy < g * g:
                return False
        if any(k[0] < x1 and x0 < k[2] and k[1] < y1 and y0 < k[3] for k in self.keep_out):
            return False
        for it in self.items:
            if len(it) == 4:
                if _rect_gap2(r, it)[0] < g * g:
                    return False
            elif _point_rect2(it[0], it[1], r) < (it[2] + g) ** 2:
                return False
        return True

    def circle_fits(self, x: int, y: int, rad: int) -> bool:
        """As :meth:`rect_fits`, for a disc: never flush, ``gap`` from everything."""
        f = self.free
        if x - rad < f[0] or y - rad < f[1] or x + rad > f[2] or y + rad > f[3]:
            return False
        reach = rad + self.gap
        for w in self.walls:
            dx = w[0] - x if w[0] > x else (x - w[2] if x > w[2] else 0)
            dy = w[1] - y if w[1] > y else (y - w[3] if y > w[3] else 0)
            if dx < reach and dy < reach and dx * dx + dy * dy < reach * reach:
                return False
        if any(_point_rect2(x, y, k) < rad * rad for k in self.keep_out):
            return False
        for it in self.items:
            if len(it) == 4:
                if _point_rect2(x, y, it) < reach * reach:
                    return False
            elif (x - it[0]) ** 2 + (y - it[1]) ** 2 < (reach + it[2]) ** 2:
                return False
        return True


def _bbox(it) -> tuple[int, int, int, int]:
    return it if len(it) == 4 else (it[0] - it[2], it[1] - it[2], it[0] + it[2], it[1] + it[2])


def _box(r, height: float, yaw: float = 0.0) -> Obstacle:
    return Obstacle(type="box", height=height, center=(_m((r[0] + r[2]) / 2), _m((r[1] + r[3]) / 2)),
                    size=(_m(r[2] - r[0]), _m(r[3] - r[1])), yaw=yaw)


def _circle(x: int, y: int, rad: int, height: float) -> Obstacle:
    return Obstacle(type="circle", height=height, center=(_m(x), _m(y)), radius=_m(rad))


_TRIES = 8  #: places tried for each piece


def _furnish(s: _Stream, p: BuildingParams, kind: str, free, room: _Room) -> list[Obstacle]:
    """Pillars, shelves and tables (rooms), cabinets (corridors) and clutter (both) on one floor ``free``."""
    out: list[Obstacle] = []
    gap = room.gap
    fx0, fy0, fx1, fy1 = free
    fw, fh = fx1 - fx0, fy1 - fy0
    area = fw * fh / 1e6

    def add_rect(r, height: float) -> None:
        room.add(r)
        out.append(_box(r, height))

    if kind == "room":
        if area >= p.hall_area and min(fw, fh) >= 6000 and s.chance(p.pillar_prob):
            spacing, rad = s.step(3000, 4500, 250), s.step(150, 300, 25)
            nx, ny = (fw - 3000) // spacing + 1, (fh - 3000) // spacing + 1
            ox, oy = fx0 + (fw - (nx - 1) * spacing) // 2, fy0 + (fh - (ny - 1) * spacing) // 2
            for ix in range(nx):
                for iy in range(ny):
                    x, y = ox + ix * spacing, oy + iy * spacing
                    if room.circle_fits(x, y, rad):
                        room.add((x, y, rad))
                        out.append(_circle(x, y, rad, p.wall_height))
    # shelves against a room's walls, cabinets against a corridor's long sides (pinching it)
    wall_m = 2 * (fw + fh if kind == "room" else max(fw, fh)) / 1000
    for _ in range(s.count(p.shelf_density * wall_m)):
        length, depth = s.step(800, 2000, _Q), s.step(300 if kind == "corridor" else 350, 600, _Q)
        height = round(0.9 + 1.1 * s.u(), 2)
        side = s.int(0, 3)  # against the wall at the bottom, right, top, left
        if kind == "corridor":
            side = (side % 2) * 2 + (1 if fh > fw else 0)  # one of its long sides
        for _ in range(_TRIES):
            if side in (0, 2):
                if length > fw or depth > fh - gap:
                    break
                x = s.step(fx0, fx1 - length, 10)
                r = (x, fy0, x + length, fy0 + depth) if side == 0 else (x, fy1 - depth, x + length, fy1)
            else:
                if length > fh or depth > fw - gap:
                    break
                y = s.step(fy0, fy1 - length, 10)
                r = (fx1 - depth, y, fx1, y + length) if side == 1 else (fx0, y, fx0 + depth, y + length)
            if room.rect_fits(r):
                add_rect(r, height)
                break
    if kind == "room":
        for _ in range(s.count(p.furniture_density * area)):
            w, d = s.step(800, 1800, _Q), s.step(600, 1000, _Q)
            if s.chance(0.5):
                w, d = d, w
            height = round(0.7 + 0.1 * s.u(), 2)
            if w > fw - 2 * gap or d > fh - 2 * gap:
                continue
            for _ in range(_TRIES):
                x, y = s.step(fx0 + gap, fx1 - gap - w, 10), s.step(fy0 + gap, fy1 - gap - d, 10)
                if room.rect_fits((x, y, x + w, y + d)):
                    add_rect((x, y, x + w, y + d), height)
                    break
    h_lo, h_hi = p.clutter_height
    for _ in range(s.count(p.clutter_density * area)):
        height = round(h_lo + (h_hi - h_lo) * s.u(), 2)
        shape = s.int(0, 2)  # a cylinder, a box flush against a wall, a box turned anyhow
        if shape == 0:
            rad = s.step(100, 250, 10)
            for _ in range(_TRIES):
                x, y = s.int(fx0 + rad, fx1 - rad), s.int(fy0 + rad, fy1 - rad)
                if room.circle_fits(x, y, rad):
                    room.add((x, y, rad))
                    out.append(_circle(x, y, rad, height))
                    break
            continue
        a, b = s.step(200, 500, 10), s.step(200, 500, 10)
        if shape == 1:
            side = s.int(0, 3)
            for _ in range(_TRIES):
                x, y = s.int(fx0, fx1 - a), s.int(fy0, fy1 - b)
                x, y = {0: (x, fy0), 1: (fx1 - a, y), 2: (x, fy1 - b), 3: (fx0, y)}[side]
                if room.rect_fits((x, y, x + a, y + b)):
                    add_rect((x, y, x + a, y + b), height)
                    break
            continue
        yaw = round(s.u() * (math.pi / 2), 3)
        rad = (math.isqrt(a * a + b * b) + 1) // 2 + 1  # the disc around the box, however turned
        for _ in range(_TRIES):
            x, y = s.int(fx0 + rad, fx1 - rad), s.int(fy0 + rad, fy1 - rad)
            if room.circle_fits(x, y, rad):
                room.add((x, y, rad))
                out.append(Obstacle(type="box", height=height, center=(_m(x), _m(y)), size=(_m(a), _m(b)), yaw=yaw))
                break
    return out


# ---------------------------------------------------------------------------------------------
# the floor


def draw_floor(seed: int, params: Optional[BuildingParams] = None) -> Floor:
    """One generated floor (module docstring) from ``seed`` (an integer >= 0)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: expected an integer >= 0, got {seed!r}")
    p = params or BuildingParams()
    s = _Stream(int(seed))
    W, H = _mm(p.size[0]), _mm(p.size[1])
    h = _mm(p.wall_thickness) // 2
    t = 2 * h
    cells = _partition(s, p, W, H, t)
    kinds, rects = [k for k, _ in cells], [r for _, r in cells]
    sides = _shared_sides(rects)
    doors = _doors(s, p, kinds, sides, t)
    pieces = _walls(p, kinds, sides, doors, W, H, t)

    def across(axis: int, c: int, lo: int, hi: int, half: int) -> tuple[int, int, int, int]:
        return (c - half, lo, c + half, hi) if axis == 0 else (lo, c - half, hi, c + half)

    wall_rects = [across(a, c, lo, hi, h) for a, c, lo, hi in pieces]
    wall_rects += [(-h, -h, W + h, h), (W - h, -h, W + h, H + h), (-h, H - h, W + h, H + h), (-h, -h, h, H + h)]
    gaps = doors + [side[2:] for side in sides if _open(kinds, side, t, _mm(p.corridor_width[0]))]  # and junctions
    keep_out = [across(a, c, lo - _DOOR_KEEP[0], hi + _DOOR_KEEP[0], h + _DOOR_KEEP[1]) for a, c, lo, hi in gaps]
    frees = [(x0 + h, y0 + h, x1 - h, y1 - h) for x0, y0, x1, y1 in rects]
    gap = _mm(p.min_gap)
    items: list = []
    furniture: list[list[Obstacle]] = []  # per room or corridor: its Obstacles
    shapes: list[list] = []  # and the same as rectangles and discs, mm
    for kind, free in zip(kinds, frees):
        room = _Room(free, wall_rects, keep_out, items, gap)
        furniture.append(_furnish(s, p, kind, free, room))
        shapes.append(room.placed)
        items += room.placed

    Wm, Hm = _m(W), _m(H)
    t_m = _m(t)
    outer = tuple(Obstacle(type="wall", height=p.wall_height, start=a, end=b, thickness=t_m)
                  for a, b in (((0.0, 0.0), (Wm, 0.0)), ((Wm, 0.0), (Wm, Hm)), ((Wm, Hm), (0.0, Hm)),
                               ((0.0, Hm), (0.0, 0.0))))
    inner = tuple(Obstacle(type="wall", height=p.wall_height, thickness=t_m,
                           start=(_m(c), _m(lo)) if a == 0 else (_m(lo), _m(c)),
                           end=(_m(c), _m(hi)) if a == 0 else (_m(hi), _m(c))) for a, c, lo, hi in pieces)
    m4 = lambda r: tuple(_m(v) for v in r)  # noqa: E731
    building = Building(rooms=tuple(m4(r) for k, r in cells if k == "room"),
                        corridors=tuple(m4(r) for k, r in cells if k == "corridor"),
                        doors=tuple(m4(across(a, c, lo, hi, h)) for a, c, lo, hi in doors))
    regions = tuple(m4(f) for f in frees)
    repaired = _check(W, H, wall_rects, shapes, frees, _mm(ROBOT_RADIUS + CHECK_MARGIN))
    for k in repaired:
        furniture[k] = []
    return Floor((Wm, Hm), outer + inner + tuple(o for f in furniture for o in f), regions, building, len(repaired))


# ---------------------------------------------------------------------------------------------
# 4. the check


def free_components(size: tuple[float, float], obstacles, clearance: float = ROBOT_RADIUS + CHECK_MARGIN,
                    resolution: float = DEFAULT_RESOLUTION, origin: tuple[float, float] = (0.0, 0.0)
                    ) -> tuple[np.ndarray, int]:
    """Label the free space of the map ``[x0, x0 + W] x [y0, y0 + H]`` for a robot of radius
    ``clearance``: the cells (``resolution`` m, as :func:`expertnav.core.worlds.rasterize` draws
    them) whose clearance (:func:`clearance_grid`) is at least ``clearance``, 8-connected as the
    planner moves. Returns (labels (H, W) int, 0 blocked, 1..n the components; n)."""
    from scipy import ndimage

    nx = max(1, math.ceil(size[0] / resolution - 1e-9))
    ny = max(1, math.ceil(size[1] / resolution - 1e-9))
    grid = OccupancyGrid(np.zeros((ny, nx), dtype=np.int8), resolution, (origin[0], origin[1], 0.0))
    data = np.zeros(grid.shape, dtype=np.int8)
    data[obstacle_mask(obstacles, grid)] = 100
    free = clearance_grid(OccupancyGrid(data, resolution, grid.origin)) >= clearance
    labels, n = ndimage.label(free, structure=np.ones((3, 3), dtype=bool))
    return labels, int(n)


def _blocked(W: int, H: int, walls: list, shapes: list, reach: int, cell: int = 50) -> np.ndarray:
    """(rows, cols) bool on ``cell`` mm cells over [0, W] x [0, H]: the cells whose centre is
    nearer than ``reach`` to a wall or a piece (the Minkowski sum with a disc: a rectangle grown by
    ``reach`` along each axis plus a disc at each corner; a wall grown to a rectangle, which blocks
    a little more at its corners and never narrows a passage between rectangles of the floor)."""
    nx, ny = -(-W // cell), -(-H // cell)
    out = np.zeros((ny, nx), dtype=bool)
    cx, cy = np.arange(nx) * cell + cell // 2, np.arange(ny) * cell + cell // 2

    def span(lo: int, hi: int, n: int) -> tuple[int, int]:  # cells whose centre lies strictly in (lo, hi)
        return max(0, (lo - cell // 2) // cell + 1), min(n, -(-(hi - cell // 2) // cell))

    def rect(x0: int, y0: int, x1: int, y1: int) -> None:
        j0, j1 = span(x0, x1, nx)
        i0, i1 = span(y0, y1, ny)
        out[i0:i1, j0:j1] = True

    def disc(x: int, y: int, r: int) -> None:
        j0, j1 = span(x - r, x + r, nx)
        i0, i1 = span(y - r, y + r, ny)
        if j1 > j0 and i1 > i0:
            out[i0:i1, j0:j1] |= (cx[None, j0:j1] - x) ** 2 + (cy[i0:i1, None] - y) ** 2 < r * r

    for x0, y0, x1, y1 in walls:
        rect(x0 - reach, y0 - reach, x1 + reach, y1 + reach)
    for it in (it for group in shapes for it in group):
        if len(it) == 3:
            disc(it[0], it[1], it[2] + reach)
            continue
        x0, y0, x1, y1 = it
        rect(x0 - reach, y0, x1 + reach, y1)
        rect(x0, y0 - reach, x1, y1 + reach)
        for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1)):
            disc(x, y, reach)
    return out


def _check(W: int, H: int, walls: list, shapes: list[list], frees: list, reach: int) -> list[int]:
    """The rooms and corridors whose furniture has to go so that the free space for a robot of
    radius ``reach`` mm is one 8-connected piece (:func:`_blocked`): while it is in several, those
    within 1 m of a piece other than the largest lose theirs. Returns their indices (so far none)."""
    from scipy import ndimage

    shapes = [list(g) for g in shapes]
    out: list[int] = []
    while True:
        labels, n = ndimage.label(~_blocked(W, H, walls, shapes, reach), structure=np.ones((3, 3), dtype=bool))
        if n <= 1:
            return out
        sizes = np.bincount(labels.ravel())
        sizes[0] = 0
        rows, cols = np.nonzero((labels > 0) & (labels != int(np.argmax(sizes))))
        xs, ys = cols * 50 + 25, rows * 50 + 25
        hit = [k for k, (x0, y0, x1, y1) in enumerate(frees) if shapes[k] and
               bool(np.any((xs >= x0 - 1000) & (xs <= x1 + 1000) & (ys >= y0 - 1000) & (ys <= y1 + 1000)))]
        if not hit:
            raise AssertionError(f"generated floor: the free space is in {n} pieces without furniture "
                                 "(a bug in the walls or doors)")
        for k in hit:
            shapes[k] = []
        out += hit
