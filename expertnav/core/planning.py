"""Global planning on an occupancy grid, and the rule that turns a path into the policy's goal.

**The planner** (:class:`GlobalPlanner`, :func:`plan_path`) finds a least-cost 8-connected cell
path with scikit-image's ``skimage.graph.MCP_Geometric`` (a move costs its length times the mean
of its two cells' costs) over the grid's clearance (:func:`expertnav.core.worlds.grid.clearance_grid`,
m from each cell's centre to the nearest blocked cell):

- clearance < ``radius`` (the robot's, 0.25 m): impassable, the body would touch;
- ``radius`` <= clearance < ``radius + margin``: ``margin_cost`` per cell length (default 10), so
  a path keeps ``radius + margin`` from obstacles wherever the map leaves room and goes through a
  narrower passage, or leaves a start near a wall, only where nothing else connects;
- elsewhere ``1 + clearance_weight * max(0, 1 - (clearance - radius - margin) / clearance_reach)``:
  with the default weight 0 the shortest path, with a weight > 0 one that keeps further away.

The cell path is then straightened wherever a straight line is no dearer (see
``GlobalPlanner._shortcut``: the 8-connected staircase goes, the clearance the path kept stays)
and, from the exact start to the exact goal, resampled to waypoints evenly spaced at most
``spacing`` m apart: an (K, 2) array in world coordinates. A start or goal off the map, in an
obstacle or closer to one than ``radius``, and a goal no passage connects to the start, are each
a :class:`PlanningError` naming which.

**Following a path** (:func:`lookahead_point`, :func:`strayed`; numpy only, in
:mod:`expertnav.core.paths` and re-exported here): the goal handed to the policy is the point
``lookahead`` m (e.g. 2-3 m) along the path beyond the path point closest to the robot, and never
past the path's end; a robot farther than a threshold from the path has strayed and should replan.
"""

from __future__ import annotations

import math
import threading

import numpy as np

from expertnav.core.constants import ROBOT_RADIUS
# the path helpers are numpy only (shared with the robot runtime); re-exported here
from expertnav.core.paths import (DEFAULT_LOOKAHEAD, DEFAULT_SPACING, DEFAULT_STRAY, PathPoint,  # noqa: F401
                                  arc_lengths, as_xy, closest_point, lookahead_point, point_at, resample_path,
                                  strayed)
from expertnav.core.worlds.grid import OccupancyGrid, clearance_grid

DEFAULT_MARGIN = 0.1  #: m of clearance kept beyond the robot radius where the map leaves room


class PlanningError(ValueError):
    """No path: a start or goal off the map or in an obstacle, or an unreachable goal."""


def _xy(p, what: str) -> tuple[float, float]:
    try:
        return as_xy(p, what)
    except ValueError as e:
        raise PlanningError(str(e)) from None


class GlobalPlanner:
    """Shortest clear paths on one grid (module docstring); the costs and scikit-image's search
    object are built once (the object on the first plan), so a replan on the same grid costs one
    search. Plans from several threads take turns on the one search object."""

    def __init__(self, grid: OccupancyGrid, radius: float = ROBOT_RADIUS, margin: float = DEFAULT_MARGIN,
                 margin_cost: float = 10.0, clearance_weight: float = 0.0, clearance_reach: float = 1.0,
                 spacing: float = DEFAULT_SPACING):
        for name, v, ok in (("radius", radius, radius >= 0), ("margin", margin, margin >= 0),
                            ("margin_cost", margin_cost, margin_cost >= 1),
                            ("clearance_weight", clearance_weight, clearance_weight >= 0),
                            ("clearance_reach", clearance_reach, clearance_reach > 0),
                            ("spacing", spacing, spacing > 0)):
            if not (math.isfinite(v) and ok):
                raise ValueError(f"{name}: expected {'at least 1' if name == 'margin_cost' else 'a number >= 0'}"
                                 f"{' (> 0)' if name in ('clearance_reach', 'spacing') else ''}, got {v!r}")
        self.grid, self.radius, self.margin, self.spacing = grid, float(radius), float(margin), float(spacing)
        self.clearance = clearance_grid(grid)
        c = self.clearance
        inflated = radius + margin
        cost = 1.0 + clearance_weight * np.clip(1.0 - (c - inflated) / clearance_reach, 0.0, 1.0)
        cost = np.where(c < inflated, float(margin_cost), cost)
        self.costs = np.where(c < radius, np.inf, cost)
        self._mcp = None  # MCP_Geometric over the costs: its construction costs as much as a search
        self._lock = threading.Lock()

    def _cell(self, p: tuple[float, float], what: str) -> tuple[int, int]:
        g = self.grid
        cell = g.world_to_cell(p)
        x, y = p
        if not g.contains(cell):
            x0, y0, x1, y1 = g.bounds()
            raise PlanningError(f"{what} ({x:g}, {y:g}) is outside the map [{x0:g}, {x1:g}] x [{y0:g}, {y1:g}]")
        c = float(self.clearance[cell[0], cell[1]])
        if g.blocked[cell[0], cell[1]]:
            raise PlanningError(f"{what} ({x:g}, {y:g}) is in an obstacle")
        if c < self.radius:
            raise PlanningError(f"{what} ({x:g}, {y:g}) is {c:.2f} m from an obstacle, closer than the robot "
                                f"radius {self.radius:g} m")
        return int(cell[0]), int(cell[1])

    def plan(self, start, goal) -> np.ndarray:
        """Waypoints (K, 2), m, from ``start`` to ``goal`` ([x, y] or a pose [x, y, yaw]), both included."""
        from skimage.graph import MCP_Geometric

        s, g = _xy(start, "start"), _xy(goal, "goal")
        sc, gc = self._cell(s, "start"), self._cell(g, "goal")
        with self._lock:  # find_costs resets the object's arrays (and its result is one of them)
            if self._mcp is None:
                self._mcp = MCP_Geometric(self.costs, fully_connected=True)
            cum, _ = self._mcp.find_costs([sc], [gc])
            reached = bool(np.isfinite(cum[gc]))
            if reached:
                cells = np.asarray(self._mcp.traceback(gc), dtype=np.int64)
                cum_cells = cum[cells[:, 0], cells[:, 1]]
        if not reached:
            raise PlanningError(f"goal ({g[0]:g}, {g[1]:g}) cannot be reached from start ({s[0]:g}, {s[1]:g}): no "
                                f"passage at least {2 * self.radius:g} m wide connects them")
        corners = self._shortcut(cells, cum_cells)
        pts = self.grid.cell_to_world(corners)
        pts[0], pts[-1] = s, g  # the exact ends, not their cells' centres
        if len(corners) == 1:
            pts = np.array([s, g])
        return resample_path(pts, self.spacing)

    def _shortcut(self, cells: np.ndarray, cum: np.ndarray) -> np.ndarray:
        """The corners of the cell path after straightening: going along it, a straight line from the
        last corner replaces the cells up to the farthest one it reaches no dearer than the path
        (the line's mean cell cost times its length, against the cumulative costs the search gave)
        and through no cell dearer than the dearest of the stretch it replaces. This takes out the
        8-connected path's staircase (up to 8% longer than a straight line) without coming nearer
        the obstacles than the path did."""
        from skimage.draw import line

        costs = self.costs
        seg_max = costs[cells[:, 0], cells[:, 1]]
        keep = [0]
        i, n = 0, len(cells)
        while i < n - 1:
            best, dearest = i + 1, max(seg_max[i], seg_max[i + 1])
            for j in range(i + 2, n):
                dearest = max(dearest, seg_max[j])
                rr, cc = line(int(cells[i, 0]), int(cells[i, 1]), int(cells[j, 0]), int(cells[j, 1]))
                c = costs[rr, cc]
                if not (c.max() <= dearest and c.mean() * math.hypot(*(cells[j] - cells[i])) <= cum[j] - cum[i] + 1e-9):
                    break
                best = j
            keep.append(best)
            i = best
        return cells[keep]


def plan_path(grid: OccupancyGrid, start, goal, **kw) -> np.ndarray:
    """``GlobalPlanner(grid, **kw).plan(start, goal)``: waypoints (K, 2) from start to goal."""
    return GlobalPlanner(grid, **kw).plan(start, goal)
