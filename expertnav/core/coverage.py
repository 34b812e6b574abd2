"""Floor coverage on an occupancy grid: a cleaning path over the reachable floor, and its accounting.

**The reachable floor** (:func:`reachable_floor`): the robot's centre may be on a cell whose
clearance (m to the nearest blocked cell, :func:`~expertnav.core.worlds.grid.clearance_grid`) is at
least the planner's ``radius`` (the simulator's collision distance, 0.3 m, for the routes'
planner) and that connects to the start (8-connected, ``scipy.ndimage.label``). The reachable free
floor is every free cell within half the cleaning width of such a centre: the floor a footprint of
that width could pass over. Coverage is measured against it.

**Coverage accounting** (:class:`CoverageMap`): the cleaning footprint is a segment of the
cleaning width across the robot's heading, centred on the robot. Between two poses it sweeps the
quadrilateral of the two segments' ends (a bow tie when the robot turns on the spot, whose two
triangles approximate the disc the segment turns through); a cell is covered when its centre lies
inside a swept quadrilateral (``skimage.draw.polygon``).

**The cleaning path** (:func:`plan_coverage`), from the robot's start, made of:

- *edge passes*: every boundary of the reachable centres with ``edge_clearance`` m of clearance
  (0.35 by default), traced at that clearance (``skimage.measure.find_contours``): along the walls
  and around every obstacle, so that the strip beside each (from ``edge_clearance - width / 2``
  to ``edge_clearance + width / 2`` m off it) is cleaned;
- *lanes*: the boustrophedon cellular decomposition (Choset and Pignon 1998) of the lane region
  (the reachable centres with ``lane_clearance`` m of clearance, 0.6 by default: lanes and their
  ends keep as far from obstacles as the goals the policy was trained on, and the edge passes
  clean the band they leave, as long as ``lane_clearance - edge_clearance <= width``),
  swept row by row: a cell ends and new ones begin where a row's free intervals split or merge;
  each cell is covered by straight lanes along x, the cleaning width (less an ``overlap``, 0 by
  default) apart on rows shared by all cells (plus a cell's bottom or top row where those leave
  more than half a width), driven back and forth, consecutive lanes joined along the cell's side
  (a straight link where the lane region holds it, else a planned path). Cells whose area is
  under a quarter of a footprint square are left to the edge passes and their neighbours.

Cells and edge passes are visited greedily: next, the unvisited one whose nearest entry (a cell's
four corner lanes, any point of a pass) is cheapest to reach from where the robot is (the
planner's costs, ``skimage.graph.MCP_Geometric``), reached by a planned transit. The result is a
list of :class:`Leg` (each a path from one waypoint to the next), the order a robot drives them.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional, Sequence

import numpy as np

from expertnav.core.planning import GlobalPlanner, PlanningError, arc_lengths, resample_path
from expertnav.core.worlds.grid import OccupancyGrid

DEFAULT_WIDTH = 0.5  #: m, the cleaning footprint's width across the heading
DEFAULT_LANE_CLEARANCE = 0.6  #: m from obstacles to the lanes (the clearance of the goals the policy was trained on)
DEFAULT_EDGE_CLEARANCE = 0.35  #: m from obstacles to the edge passes (5 cm more than the collision distance)


@dataclasses.dataclass(frozen=True)
class Leg:
    """One stretch of the cleaning path: ``kind`` 'lane', 'link' (between two lanes of a cell),
    'edge' (a pass along a boundary) or 'transit' (a planned path to the next cell or pass);
    ``path`` (K, 2) from the previous waypoint to this leg's end, its waypoint."""

    kind: str
    path: np.ndarray

    @property
    def length(self) -> float:
        return float(arc_lengths(self.path)[-1])


@dataclasses.dataclass
class CoveragePlan:
    """The legs in driving order, the grid, the reachable centres and floor ((H, W) bool), the
    lane region, the decomposition (``cells``: lists of (row, lo, hi) per cell) and the width."""

    legs: list[Leg]
    grid: OccupancyGrid
    centres: np.ndarray
    floor: np.ndarray
    lanes_region: np.ndarray
    cells: list[list[tuple[int, int, int]]]
    width: float

    @property
    def length(self) -> float:
        """m: the whole path's length."""
        return float(sum(leg.length for leg in self.legs))

    def path(self) -> np.ndarray:
        """(K, 2): every leg, joined."""
        return np.concatenate([self.legs[0].path] + [leg.path[1:] for leg in self.legs[1:]])


# ---------------------------------------------------------------------------------------------
# the floor


def _component(mask: np.ndarray, cell) -> np.ndarray:
    """The 8-connected component of ``mask`` holding ``cell`` (row, col); empty if it is not in it."""
    from scipy import ndimage

    labels, _ = ndimage.label(mask, structure=np.ones((3, 3), dtype=bool))
    r, c = int(cell[0]), int(cell[1])
    h, w = mask.shape
    if not (0 <= r < h and 0 <= c < w) or labels[r, c] == 0:
        return np.zeros_like(mask)
    return labels == labels[r, c]


def reachable_floor(planner: GlobalPlanner, start, width: float = DEFAULT_WIDTH) -> tuple[np.ndarray, np.ndarray]:
    """(centres, floor), (H, W) bool each: the reachable centres and the reachable free floor
    (module docstring). The start must lie on a reachable centre (PlanningError otherwise)."""
    from scipy import ndimage

    grid = planner.grid
    cell = grid.world_to_cell(np.asarray(start, dtype=np.float64).reshape(-1)[:2])
    centres = _component(planner.clearance >= planner.radius, cell)
    if not centres.any():
        x, y = np.asarray(start, dtype=np.float64).reshape(-1)[:2]
        raise PlanningError(f"start ({x:g}, {y:g}) is not {planner.radius:g} m clear of the obstacles, where the "
                            "robot's centre may be")
    dist = ndimage.distance_transform_edt(~centres) * grid.resolution  # m from each cell to a centre
    floor = (dist <= width / 2.0 + 1e-9) & ~grid.blocked
    return centres, floor


# ---------------------------------------------------------------------------------------------
# accounting


class CoverageMap:
    """The cells a footprint of ``width`` m across the heading has swept (module docstring), on
    ``grid``; ``floor`` (H, W) bool, what :meth:`fraction` counts against (default every free cell)."""

    def __init__(self, grid: OccupancyGrid, width: float = DEFAULT_WIDTH, floor: Optional[np.ndarray] = None):
        if not (math.isfinite(width) and width > 0):
            raise ValueError(f"width: expected a positive number of m, got {width!r}")
        self.grid, self.width = grid, float(width)
        self.floor = ~grid.blocked if floor is None else np.asarray(floor, dtype=bool)
        self.covered = np.zeros(grid.shape, dtype=bool)

    def _ends(self, pose: np.ndarray) -> np.ndarray:
        """(2, 2) world points: the footprint's left and right ends at ``pose``."""
        x, y, yaw = pose
        h = self.width / 2.0
        n = np.array([-math.sin(yaw), math.cos(yaw)]) * h
        return np.array([[x + n[0], y + n[1]], [x - n[0], y - n[1]]])

    def sweep(self, pose0, pose1) -> int:
        """Mark what the footprint sweeps from ``pose0`` to ``pose1`` ([x, y, yaw]); the number of
        cells newly covered."""
        from skimage.draw import polygon

        a, b = self._ends(np.asarray(pose0, dtype=np.float64)), self._ends(np.asarray(pose1, dtype=np.float64))
        quad = np.array([a[0], a[1], b[1], b[0]])
        g = self.grid.to_grid_frame(quad) - 0.5  # skimage's (col, row) with cell centres on integers
        rr, cc = polygon(g[:, 1], g[:, 0], shape=self.covered.shape)
        if rr.size == 0:
            return 0
        new = int((~self.covered[rr, cc]).sum())
        self.covered[rr, cc] = True
        return new

    def sweep_poses(self, poses) -> None:
        """:meth:`sweep` between each pair of consecutive poses (T, 3)."""
        p = np.asarray(poses, dtype=np.float64)
        for i in range(len(p) - 1):
            self.sweep(p[i], p[i + 1])

    def fraction(self) -> float:
        """The covered share of the floor (0 for an empty floor)."""
        n = int(self.floor.sum())
        return float((self.covered & self.floor).sum() / n) if n else 0.0

    def area(self) -> tuple[float, float]:
        """(covered floor, floor), m^2."""
        a = self.grid.resolution ** 2
        return float((self.covered & self.floor).sum() * a), float(self.floor.sum() * a)


def ideal_poses(path, step: float = 0.05, turn_step: float = 0.1) -> np.ndarray:
    """Poses (T, 3) of a robot that follows ``path`` (K, 2) exactly, at most ``step`` m apart,
    heading along each segment and turning on the spot (at most ``turn_step`` rad at a time)
    where the path bends: the kinematic ideal of a coverage path."""
    p = np.asarray(path, dtype=np.float64)
    d = np.diff(p, axis=0)
    keep = np.hypot(d[:, 0], d[:, 1]) > 1e-9
    seg_a, seg_b = p[:-1][keep], p[1:][keep]
    out: list[np.ndarray] = []
    yaw_prev = None
    for a, b in zip(seg_a, seg_b):
        yaw = math.atan2(b[1] - a[1], b[0] - a[0])
        if yaw_prev is not None:
            dy = (yaw - yaw_prev + math.pi) % (2 * math.pi) - math.pi
            n = max(1, math.ceil(abs(dy) / turn_step))
            out += [np.array([a[0], a[1], yaw_prev + dy * k / n]) for k in range(1, n + 1)]
        n = max(1, math.ceil(math.hypot(*(b - a)) / step))
        out += [np.array([*(a + (b - a) * k / n), yaw]) for k in range(0 if yaw_prev is None else 1, n + 1)]
        yaw_prev = yaw
    return np.asarray(out) if out else np.zeros((0, 3))


# ---------------------------------------------------------------------------------------------
# the decomposition


def _intervals(row: np.ndarray) -> list[tuple[int, int]]:
    """Runs of True in a 1-D bool array as (lo, hi) inclusive."""
    d = np.diff(np.concatenate([[0], row.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), (np.flatnonzero(d == -1) - 1).tolist()))


def boustrophedon_cells(mask: np.ndarray) -> list[list[tuple[int, int, int]]]:
    """The boustrophedon cellular decomposition of ``mask`` (H, W) bool swept along the rows:
    each cell a list of (row, lo, hi), one free interval per row, on consecutive rows. An interval
    continues the cell of the interval below it when each is the other's only overlapping
    neighbour (no split, no merge); otherwise it starts a new cell."""
    cells: list[list[tuple[int, int, int]]] = []
    prev: list[tuple[int, int]] = []
    prev_cell: list[int] = []
    for r in range(mask.shape[0]):
        cur = _intervals(mask[r])
        below = [[j for j, (lo2, hi2) in enumerate(prev) if lo2 <= hi and lo <= hi2] for lo, hi in cur]
        above = [[i for i, (lo, hi) in enumerate(cur) if lo2 <= hi and lo <= hi2] for lo2, hi2 in prev]
        cur_cell = []
        for i, (lo, hi) in enumerate(cur):
            b = below[i]
            if len(b) == 1 and len(above[b[0]]) == 1:
                k = prev_cell[b[0]]
            else:
                k = len(cells)
                cells.append([])
            cells[k].append((r, lo, hi))
            cur_cell.append(k)
        prev, prev_cell = cur, cur_cell
    return cells


def _cell_lanes(cell: list[tuple[int, int, int]], grid: OccupancyGrid, pitch: float, base: int) -> list[np.ndarray]:
    """The lanes (2, 2) of a cell, bottom to top, each from its row's low end to its high end: on
    the rows ``base + k * step`` (step: ``pitch`` m in rows, shared by every cell, so that lanes of
    neighbouring cells line up), plus the cell's bottom and top rows where the nearest lane is more
    than half a step away; one lane on its middle row when none of those rows falls inside it."""
    step = max(1, int(math.floor(pitch / grid.resolution + 1e-9)))
    r0, r1 = cell[0][0], cell[-1][0]
    rows = list(range(base + math.ceil((r0 - base) / step) * step, r1 + 1, step))
    if not rows:
        rows = [(r0 + r1) // 2] if r1 - r0 <= step else [r0, r1]
    if rows[0] - r0 > step / 2:
        rows.insert(0, r0)
    if r1 - rows[-1] > step / 2:
        rows.append(r1)
    by_row = {r: (lo, hi) for r, lo, hi in cell}
    return [grid.cell_to_world(np.array([[r, by_row[r][0]], [r, by_row[r][1]]])) for r in rows]


def _line_clear(mask: np.ndarray, grid: OccupancyGrid, a, b) -> bool:
    """Whether every cell on the line from ``a`` to ``b`` (world points) is in ``mask``."""
    from skimage.draw import line

    ca, cb = grid.world_to_cell(np.array([a, b]))
    rr, cc = line(int(ca[0]), int(ca[1]), int(cb[0]), int(cb[1]))
    ok = grid.contains(np.stack([rr, cc], axis=-1))
    return bool(ok.all() and mask[rr, cc].all())


def _edges(region: np.ndarray, grid: OccupancyGrid, min_length: float) -> list[np.ndarray]:
    """Closed loops (K, 2), world points, along the boundaries of ``region`` (its cells' level 0.5,
    half a cell outside its boundary cells' centres), at least ``min_length`` m long."""
    from skimage.measure import find_contours

    loops = []
    for c in find_contours(np.pad(region, 1).astype(np.float64), 0.5):
        pts = grid.cell_to_world(c - 1.0)  # (row, col) of the padded array -> world
        if arc_lengths(pts)[-1] >= min_length:
            loops.append(pts)
    return loops


def plan_coverage(planner: GlobalPlanner, start, width: float = DEFAULT_WIDTH,
                  lane_clearance: float = DEFAULT_LANE_CLEARANCE, edge_clearance: float = DEFAULT_EDGE_CLEARANCE,
                  edges: bool = True, spacing: Optional[float] = None, overlap: float = 0.0) -> CoveragePlan:
    """The cleaning path from ``start`` over the floor reachable from it (module docstring).
    ``spacing``: m between the waypoints of a leg's path (default the planner's); ``overlap``: m
    by which neighbouring lanes' footprints overlap (lanes ``width - overlap`` apart), so that a
    controller's tracking error leaves no strip between them."""
    from skimage.graph import MCP_Geometric

    if not (math.isfinite(width) and width > 0):
        raise ValueError(f"width: expected a positive number of m, got {width!r}")
    if not (0.0 <= overlap < width):
        raise ValueError(f"overlap: expected m in [0, width = {width:g}), got {overlap!r}")
    grid, res = planner.grid, planner.grid.resolution
    spacing = spacing or planner.spacing
    start_xy = np.asarray(start, dtype=np.float64).reshape(-1)[:2]
    centres, floor = reachable_floor(planner, start_xy, width)
    region = centres & (planner.clearance >= max(lane_clearance, planner.radius))
    cells = boustrophedon_cells(region)
    min_cells = (width / res) ** 2 / 4.0
    base = int(np.flatnonzero(region.any(axis=1))[0]) if region.any() else 0
    units: list[tuple[str, list[np.ndarray]]] = []  # ('cell', lanes) or ('edge', [loop])
    for cell in cells:
        if sum(hi - lo + 1 for _, lo, hi in cell) >= min_cells:
            units.append(("cell", _cell_lanes(cell, grid, width - overlap, base)))
    if edges:  # traced half a cell outside their region's cells: that region keeps half a cell more
        edge_region = centres & (planner.clearance >= max(edge_clearance, planner.radius) + res / 2.0)
        units += [("edge", [loop]) for loop in _edges(edge_region, grid, min_length=2.0 * width)]

    legs: list[Leg] = []
    here = start_xy.copy()
    todo = list(range(len(units)))
    while todo:
        mcp = MCP_Geometric(planner.costs, fully_connected=True)
        cum, _ = mcp.find_costs([tuple(int(v) for v in grid.world_to_cell(here))])
        best = None
        for u in todo:
            kind, parts = units[u]
            if kind == "cell":
                options = [(False, False), (False, True), (True, False), (True, True)]  # (top first, flip)
                for top, flip in options:
                    lane = parts[-1] if top else parts[0]
                    entry = lane[1] if flip else lane[0]
                    c = grid.world_to_cell(entry)
                    cost = float(cum[c[0], c[1]])
                    if best is None or cost < best[0]:
                        best = (cost, u, (top, flip))
            else:
                loop = parts[0]
                cc = grid.world_to_cell(loop)
                ok = grid.contains(cc)
                costs = np.where(ok, cum[np.clip(cc[:, 0], 0, grid.shape[0] - 1),
                                         np.clip(cc[:, 1], 0, grid.shape[1] - 1)], np.inf)
                k = int(np.argmin(costs))
                if best is None or costs[k] < best[0]:
                    best = (float(costs[k]), u, k)
        cost, u, how = best
        todo.remove(u)
        if not math.isfinite(cost):
            continue  # nothing left that a plan reaches
        kind, parts = units[u]
        if kind == "cell":
            top, flip = how
            lanes = parts[::-1] if top else list(parts)
            seq = []
            for j, lane in enumerate(lanes):
                forward = (j % 2 == 0) != flip
                seq.append(lane if forward else lane[::-1])
        else:
            loop = parts[0]
            k = how
            ring = np.concatenate([loop[k:-1], loop[:k], loop[k:k + 1]]) if np.allclose(loop[0], loop[-1]) \
                else np.concatenate([loop[k:], loop[:k + 1]])
            seq = [ring]
        first = seq[0][0]
        if np.hypot(*(first - here)) > 1e-6:
            legs.append(Leg("transit", _connect(planner, region, here, first, spacing)))
        for j, piece in enumerate(seq):
            if j > 0:
                legs.append(Leg("link", _connect(planner, region, seq[j - 1][-1], piece[0], spacing)))
            legs.append(Leg("edge" if kind == "edge" else "lane", resample_path(piece, spacing)))
        here = seq[-1][-1].copy()
    legs = [leg for leg in legs if len(leg.path) >= 2 and leg.length > 1e-6]
    return CoveragePlan(legs, grid, centres, floor, region, cells, float(width))


def _connect(planner: GlobalPlanner, region: np.ndarray, a, b, spacing: float) -> np.ndarray:
    """A path from ``a`` to ``b``: straight where the lane region holds the line, else planned
    (the straight line where even the planner finds none)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if _line_clear(region, planner.grid, a, b):
        return resample_path(np.array([a, b]), spacing)
    try:
        return planner.plan(a, b)
    except PlanningError:
        return resample_path(np.array([a, b]), spacing)


def legs_waypoints(legs: Sequence[Leg]) -> np.ndarray:
    """(L, 2): each leg's end, the waypoints in driving order."""
    return np.array([leg.path[-1] for leg in legs]) if legs else np.zeros((0, 2))
