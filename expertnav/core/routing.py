"""Following a global plan: the goal handed to a local planner, and when to plan again.

:class:`RouteFollower` keeps one robot's plan to one goal on an occupancy grid (a
:class:`~expertnav.core.planning.GlobalPlanner` over the world's inflated grid) and, at every
control step, turns the robot's pose (and its lidar scan, where it has one) into the **waypoint**:
the point to hand the policy as its goal, from which the observation's delta and theta are built
exactly as for any other goal. It needs numpy and the planner only (no simulator), so the
simulated routes (:mod:`expertnav.experiments.routes`) and a robot's node can share it.

**The waypoint** (:func:`~expertnav.core.planning.lookahead_point`): ``lookahead`` m (2.5 by
default, inside the 1.5-6 m goal distances the policy was trained on) along the path beyond the
path point closest to the robot, never past the path's end. The closest point is searched only
from the progress made so far (``s``, m along the path) up to ``window`` m beyond it, so that it
never jumps back, nor ahead to a later stretch of the path behind a wall. With ``in_sight`` (the
default) the waypoint is pulled back along the path, in eighths of the lookahead, until the
straight line from the robot to it keeps the plan's clearance (radius + margin, or the least of
its two ends' where they have less): a waypoint round a corner would have the policy cut it.

**Planning again** (``replans`` counts them, ``reasons`` says why; every replan starts at the
robot's pose and ends at the same final goal):

- *strayed*: the robot is more than ``stray`` m (1.0) from the path;
- *blocked*: a lidar return that the static grid does not explain (farther than ``static_tol`` m,
  0.15, from every blocked cell of the map: a mover, a person, a box left in the way) lies within
  ``block_dist`` m (radius + margin, 0.35) of the path ahead of the robot (the next
  ``block_horizon`` m, 4.0). Such returns are drawn into an overlay of blocked cells that every
  later plan of this follower keeps (the static map and the overlay together); a return already in
  the overlay does not trigger again, and at most one such replan happens per ``block_cooldown``
  steps (5);
- *no progress*: ``s`` has not grown by ``progress`` m (0.5) for ``patience`` steps (100, 10 s).

A follower of a given path (``rejoin``: a coverage leg) plans back to the path ``rejoin`` m ahead
of the progress made and goes on along it, rather than straight to the path's end. A replan that
fails (the pose too close to an obstacle for the planner, or the overlay closing every passage)
falls back to the static map alone, then to keeping the old path; ``failures`` counts those.
"""

from __future__ import annotations

import collections
import dataclasses
import math
from typing import Optional

import numpy as np

from expertnav.core.constants import MAX_RANGE
from expertnav.core.geometry import point_segment_distance
from expertnav.core.paths import DEFAULT_WINDOW, progress_in_window
from expertnav.core.planning import (DEFAULT_LOOKAHEAD, DEFAULT_STRAY, GlobalPlanner, PlanningError, arc_lengths,
                                     point_at)
from expertnav.core.worlds.grid import BEAM_ANGLES, OCCUPIED, OccupancyGrid


@dataclasses.dataclass(frozen=True)
class FollowRules:
    """The waypoint and replanning rules of :class:`RouteFollower` (module docstring)."""

    lookahead: float = DEFAULT_LOOKAHEAD
    """m along the path from the robot's closest point to the waypoint."""
    in_sight: bool = True
    """pull the waypoint back along the path until the straight line to it keeps clear (see
    :meth:`RouteFollower.waypoint`), so that it is not handed round a corner."""
    window: float = DEFAULT_WINDOW
    """m beyond the progress made in which the closest path point is searched."""
    stray: float = DEFAULT_STRAY
    """m from the path beyond which the robot has strayed (replan)."""
    block_dist: Optional[float] = None
    """m: an unexplained lidar return this close to the path ahead blocks it (None: the planner's radius + margin)."""
    block_horizon: float = 4.0
    """m of path ahead of the robot checked against unexplained returns."""
    static_tol: float = 0.15
    """m: a return this close to a blocked cell of the map is the map's own obstacle."""
    block_cooldown: int = 5
    """steps between two replans for a blocked path."""
    progress: float = 0.5
    """m of progress along the path that resets the no-progress clock."""
    patience: int = 100
    """steps without ``progress`` m of progress before a replan (None or 0: never)."""

    def __post_init__(self) -> None:
        for name in ("lookahead", "window", "stray", "block_horizon", "static_tol", "progress"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: expected a distance >= 0, got {v!r}")
        if self.block_dist is not None and not (math.isfinite(self.block_dist) and self.block_dist >= 0):
            raise ValueError(f"block_dist: expected a distance >= 0 or None, got {self.block_dist!r}")


class RouteFollower:
    """One robot's plan to ``goal`` on ``planner``'s grid, and its waypoint (module docstring).

    ``path``: a path to start from (a route's plan, a coverage lane) instead of planning one at
    :meth:`start`. ``rejoin``: follow ``path`` itself (a coverage leg): a replan plans back to the
    path point ``rejoin`` m beyond the progress made and goes on along the rest of the path (else,
    and where that fails, a replan plans to the goal).
    Attributes: ``path`` (K, 2), ``s`` (m of progress along it), ``replans``, ``reasons`` (a
    Counter of 'strayed', 'blocked', 'no_progress'), ``failures``, ``planned_length`` (m, the first
    plan's length), ``overlay`` ((H, W) bool: the cells marked blocked from the lidar).
    """

    def __init__(self, planner: GlobalPlanner, goal, rules: FollowRules = FollowRules(),
                 path: Optional[np.ndarray] = None, rejoin: Optional[float] = None):
        self.planner, self.rules = planner, rules
        self.rejoin = rejoin
        self.goal = np.asarray(goal, dtype=np.float64).reshape(-1)[:2].copy()
        self.block_dist = (planner.radius + planner.margin) if rules.block_dist is None else rules.block_dist
        self.overlay = np.zeros(planner.grid.shape, dtype=bool)
        self._overlay_planner: Optional[GlobalPlanner] = None
        self.replans, self.failures = 0, 0
        self.reasons: collections.Counter = collections.Counter()
        self.path = None if path is None else np.asarray(path, dtype=np.float64)
        self.planned_length = float("nan")
        self._t = 0  # steps since start
        self._last_block = -10 ** 9
        self._pending_block = False  # a blocking return seen during the cooldown
        self._last, self._last_distance = None, 0.0  # the last progress query and its answer
        if self.path is not None:
            self._set_path(self.path, first=True)

    # ------------------------------------------------------------------ the plan
    def _set_path(self, path: np.ndarray, first: bool = False) -> None:
        self.path = path
        self._cum = arc_lengths(path)
        self.s = 0.0
        self._best, self._best_t = 0.0, self._t
        if first:
            self.planned_length = float(self._cum[-1])

    @property
    def length(self) -> float:
        """m: the current path's length."""
        return float(self._cum[-1])

    def start(self, pose) -> np.ndarray:
        """Plan from ``pose`` to the goal (PlanningError if there is no path); the path (K, 2)."""
        self._set_path(self.planner.plan(pose, self.goal), first=True)
        return self.path

    def replan(self, pose, reason: str = "recovery", rejoin: Optional[float] = None) -> bool:
        """Plan again from ``pose`` now (e.g. after backing off from a collision); whether a new
        path was found (else the old one is kept). ``rejoin``: m ahead of the progress where this
        plan rejoins the path (default the follower's own ``rejoin``)."""
        ok = self._replan(np.asarray(pose, dtype=np.float64).reshape(-1), reason, rejoin)
        if ok:
            self._progress(pose)
        return ok

    def _replan(self, pose, reason: str, rejoin: Optional[float] = None) -> bool:
        planners = ([self._with_overlay()] if self.overlay.any() else []) + [self.planner]
        ends = [(self.goal, None)]
        rejoin = self.rejoin if rejoin is None else rejoin
        if rejoin is not None and self.s + rejoin < self.length:
            tail = self._tail(self.s + rejoin)
            ends.insert(0, (tail[0], tail))
        for p in planners:
            for end, tail in ends:
                try:
                    path = p.plan(pose, end)
                except PlanningError:
                    continue
                self._set_path(path if tail is None else np.concatenate([path, tail[1:]]))
                break
            else:
                continue
            self.replans += 1
            self.reasons[reason] += 1
            return True
        self.failures += 1
        self._best, self._best_t = self.s, self._t  # no new clock: wait a patience before trying again
        return False

    def _tail(self, s0: float) -> np.ndarray:
        """The current path from ``s0`` m along it to its end."""
        return np.concatenate([point_at(self.path, s0)[None], self.path[self._cum > s0]])

    def _with_overlay(self) -> GlobalPlanner:
        if self._overlay_planner is None:
            p = self.planner
            g = p.grid
            data = np.where(self.overlay, np.int8(OCCUPIED), g.data)
            grid = OccupancyGrid(data, g.resolution, g.origin, g.unknown)
            over = GlobalPlanner(grid, radius=p.radius, margin=p.margin, spacing=p.spacing)
            # the static planner's costs (its margin cost and clearance weight) where the overlay adds none
            over.costs = np.maximum(over.costs, p.costs)
            self._overlay_planner = over
        return self._overlay_planner

    # ------------------------------------------------------------------ one step
    def _progress(self, pose) -> float:
        """The closest path point's distance, updating ``s`` (searched in [s, s + window])."""
        key = (self.path, self.s, float(pose[0]), float(pose[1]))
        if self._last is not None and self._last[0] is key[0] and self._last[1:] == key[1:]:
            return self._last_distance  # the same pose on the same path again (done, then update)
        near = progress_in_window(self.path, self._cum, self.s, pose, self.rules.window)
        self.s = near.s
        self._last, self._last_distance = (self.path, self.s, key[2], key[3]), near.distance
        return near.distance

    def _unexplained(self, pose, scan) -> np.ndarray:
        """World points (M, 2) of the scan's returns the static map does not explain."""
        r = np.asarray(scan, dtype=np.float64)
        hit = r < MAX_RANGE - 1e-6
        if not hit.any():
            return np.zeros((0, 2))
        a = pose[2] + BEAM_ANGLES[hit]
        pts = np.stack([pose[0] + r[hit] * np.cos(a), pose[1] + r[hit] * np.sin(a)], axis=1)
        far = self.planner.grid.lookup(self.planner.clearance, pts, outside=0.0) > self.rules.static_tol
        return pts[far]

    def _blocks(self, pose, scan) -> bool:
        """Mark unexplained returns in the overlay; whether a new one lies on the path ahead."""
        pts = self._unexplained(pose, scan)
        if not len(pts):
            return False
        g = self.planner.grid
        cells = g.world_to_cell(pts)
        ok = g.contains(cells)
        cells, pts = cells[ok], pts[ok]
        new = ~self.overlay[cells[:, 0], cells[:, 1]]
        if not new.any():
            return False
        self.overlay[cells[new, 0], cells[new, 1]] = True
        self._overlay_planner = None
        ahead = self._ahead()
        segs = np.concatenate([ahead[:-1], ahead[1:]], axis=1)
        return bool(point_segment_distance(pts[new], segs).min() < self.block_dist)

    def _ahead(self) -> np.ndarray:
        """The path from the robot's closest point up to ``block_horizon`` m beyond it."""
        cum = self._cum
        s1 = self.s + self.rules.block_horizon
        inner = self.path[(cum > self.s) & (cum < s1)]
        return np.concatenate([point_at(self.path, self.s)[None], inner, point_at(self.path, s1)[None]])

    def update(self, pose, scan=None) -> np.ndarray:
        """One control step: progress, the replanning rules, and the waypoint (2,) for ``pose``
        ([x, y, yaw]); ``scan``: the (180,) ranges of the simulator's beams, m (None: no lidar rule)."""
        if self.path is None:
            self.start(pose)
        pose = np.asarray(pose, dtype=np.float64).reshape(-1)
        self._t += 1
        r = self.rules
        dist = self._progress(pose)
        if self.s >= self._best + r.progress:
            self._best, self._best_t = self.s, self._t
        reason = None
        if dist > r.stray:
            reason = "strayed"
        elif scan is not None and (self._blocks(pose, scan) or self._pending_block):
            self._pending_block = self._t - self._last_block < r.block_cooldown
            if not self._pending_block:
                reason = "blocked"
                self._last_block = self._t
        elif r.patience and self._t - self._best_t >= r.patience and self.length - self.s > r.progress:
            reason = "no_progress"
        if reason is not None and self._replan(pose, reason):
            self._progress(pose)
        return self.waypoint(pose)

    def waypoint(self, pose) -> np.ndarray:
        """The point ``lookahead`` m along the path beyond the progress made; with ``in_sight``,
        the farthest of the points ``lookahead`` * (1, 7/8, ..., 1/8) m along whose straight line
        from the robot keeps the clearance of the plan (radius + margin, or the least of the two
        ends' where they have less), else the nearest of them."""
        r = self.rules
        if not r.in_sight:
            return point_at(self.path, self.s + r.lookahead)
        from skimage.draw import line

        p = self.planner
        g, clear = p.grid, p.clearance
        here = g.world_to_cell(np.asarray(pose, dtype=np.float64).reshape(-1)[:2])
        c0 = float(g.lookup(clear, np.asarray(pose, dtype=np.float64).reshape(-1)[None, :2], 0.0)[0])
        pt = None
        for k in range(8):
            pt = point_at(self.path, self.s + r.lookahead * (1.0 - k / 8.0))
            cell = g.world_to_cell(pt)
            rr, cc = line(int(here[0]), int(here[1]), int(cell[0]), int(cell[1]))
            ok = g.contains(np.stack([rr, cc], axis=-1))
            if not ok.all():
                continue
            need = min(p.radius + p.margin, c0, float(clear[cell[0], cell[1]])) - g.resolution
            if clear[rr, cc].min() >= need:
                return pt
        return pt

    def progress(self, pose) -> float:
        """Update the progress along the path (``s``, m) for ``pose`` and return it."""
        if self.path is not None:
            self._progress(np.asarray(pose, dtype=np.float64).reshape(-1))
        return self.s

    def done(self, pose, reach: float) -> bool:
        """Whether the robot is within ``reach`` m of the path's end, with the progress along the
        path within 1 m (or ``reach``) of it (so that a loop, which ends where it starts, is driven first)."""
        p = np.asarray(pose, dtype=np.float64).reshape(-1)
        if self.path is None:
            return False
        self._progress(p)
        return (math.hypot(p[0] - self.path[-1, 0], p[1] - self.path[-1, 1]) < reach
                and self.s >= self.length - max(1.0, reach))

    def summary(self) -> dict:
        """replans, the reasons, failures and the first plan's length (m), as plain data."""
        return {"replans": self.replans, "replan_reasons": dict(self.reasons), "replan_failures": self.failures,
                "planned_length": self.planned_length}
