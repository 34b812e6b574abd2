"""Planning on the robot's ``/map``: the node plans its own path to a goal and follows it.

With the nodes' ``plan_on_map`` parameter on, the node subscribes to a ``nav_msgs/OccupancyGrid``
(``/map``: map_server's, Nav2's ``map_server`` or a SLAM node's) and, for each goal, plans with
:class:`expertnav.core.planning.GlobalPlanner` and follows the plan with
:class:`expertnav.core.routing.RouteFollower`: the simulated routes' waypoint (in sight along the
plan) and their replanning (strayed, blocked by what the lidar sees, no progress; docs/routes.md).
This module needs the planner (scikit-image), so the ``train`` extra; the robot runtime itself
(:mod:`expertnav.deploy.runtime`) does not.

**Frames.** The plan is made in the map's frame (the message's ``header.frame_id``, e.g. ``map``).
The odometry frame is taken as the map frame, unless a fixed ``map_to_odom`` offset (x, y, yaw:
the pose of the odometry frame's origin in the map frame, m, m, rad; map->odom as tf names it)
says otherwise: the robot's odometry pose is moved into the map frame by it, and the waypoint back.
A goal may be given in the map frame or in the odometry frame (or with no frame: the odometry's).
No tf lookups: a localiser that moves map->odom (AMCL, SLAM) is not followed; the offset is fixed.

**The planner** is the routes' (``expertnav.experiments.routes.PLANNER``): the collision distance
(0.3 m) impassable, 0.5 m of clearance kept where there is room, clearance up to 1.5 m preferred.
Unknown cells block (map_server's ``-1``). A new map replaces the planner; a route on the old one
plans again on the new one at its next step (and keeps its old plan where the new map has none).
"""

from __future__ import annotations

import dataclasses
import math
import threading
from typing import Any, Optional

import numpy as np

from expertnav.core.constants import ETA_DELTA, ETA_L
from expertnav.core.planning import GlobalPlanner, PlanningError
from expertnav.core.routing import FollowRules, RouteFollower
from expertnav.core.worlds.grid import OccupancyGrid

#: the routes' planner (expertnav.experiments.routes.PLANNER)
ROBOT_PLANNER = dict(radius=ETA_L, margin=0.2, clearance_weight=1.0, clearance_reach=1.0)
RETRY_S = 1.0  #: s between two tries to plan a goal that could not be planned


@dataclasses.dataclass(frozen=True)
class MapToOdom:
    """The odometry frame's origin in the map frame: x, y (m), yaw (rad)."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    def pose_to_map(self, pose) -> np.ndarray:
        """An odometry-frame pose [x, y, yaw] in the map frame (3,)."""
        x, y, yaw = (float(v) for v in pose)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([self.x + c * x - s * y, self.y + s * x + c * y, yaw + self.yaw])

    def point_to_odom(self, xy) -> np.ndarray:
        """A map-frame point [x, y] in the odometry frame (2,)."""
        dx, dy = float(xy[0]) - self.x, float(xy[1]) - self.y
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([c * dx + s * dy, -s * dx + c * dy])


def grid_from_message(msg: Any) -> OccupancyGrid:
    """A ``nav_msgs/OccupancyGrid`` as an :class:`OccupancyGrid` (``data`` row-major from the cell
    at ``info.origin``, row 0 the smallest y: the same layout); ValueError for a grid whose size
    does not match its data or whose origin is tilted out of the plane."""
    from expertnav.deploy.ros.controller import yaw_from_quaternion

    info = msg.info
    w, h = int(info.width), int(info.height)
    data = np.asarray(msg.data, dtype=np.int16)
    if w <= 0 or h <= 0 or data.size != w * h:
        raise ValueError(f"map: {data.size} cells for a {w} x {h} grid")
    q = info.origin.orientation
    if abs(float(q.x)) > 1e-6 or abs(float(q.y)) > 1e-6:
        raise ValueError("map: the origin's orientation is not a rotation about z")
    yaw = 0.0 if (q.x, q.y, q.z, q.w) == (0, 0, 0, 0) else yaw_from_quaternion(q)
    o = info.origin.position
    return OccupancyGrid(data.reshape(h, w), float(info.resolution), (float(o.x), float(o.y), yaw))


class MapPlanning:
    """The latest map, its planner and the offset to the odometry frame (module docstring).
    ``lookahead``: m, the waypoint's distance along the plan. :meth:`set_map` may come from any thread."""

    def __init__(self, map_to_odom: MapToOdom | tuple = MapToOdom(), lookahead: float = 1.0,
                 planner_kw: Optional[dict] = None) -> None:
        self.map_to_odom = map_to_odom if isinstance(map_to_odom, MapToOdom) else MapToOdom(*map_to_odom)
        self.lookahead = float(lookahead)
        self.planner_kw = dict(ROBOT_PLANNER if planner_kw is None else planner_kw)
        self.rules = FollowRules(lookahead=self.lookahead)
        self.planner: Optional[GlobalPlanner] = None
        self.frame = ""
        self.version = 0  # counts the maps
        self._lock = threading.Lock()

    def set_map(self, grid: OccupancyGrid, frame: str = "") -> None:
        """A new map in ``frame`` (its costs are computed here, in the caller's thread)."""
        planner = GlobalPlanner(grid, **self.planner_kw)
        with self._lock:
            self.planner, self.frame = planner, frame.lstrip("/")
            self.version += 1

    def route(self, goal, frame: str, odom_frame: str) -> "MapRoute":
        """A route to ``goal`` ([x, y] in ``frame``: the map's, or the odometry's when it is
        ``odom_frame`` or empty); ValueError for a goal in another frame."""
        frame, odom_frame = (frame or "").lstrip("/"), (odom_frame or "").lstrip("/")
        if frame and frame == self.frame:
            g = np.asarray(goal, dtype=np.float64)[:2]
        elif not frame or frame == odom_frame:
            g = self.map_to_odom.pose_to_map([goal[0], goal[1], 0.0])[:2]
        else:
            raise ValueError(f"goal frame {frame!r} is neither the map frame {self.frame!r} nor the odometry "
                             f"frame {odom_frame!r}")
        return MapRoute(self, g)


class MapRoute:
    """One goal's plan on the latest map, followed from odometry poses (:class:`RouteFollower`)."""

    def __init__(self, planning: MapPlanning, goal_map: np.ndarray) -> None:
        self.planning, self.goal_map = planning, goal_map
        self.follower: Optional[RouteFollower] = None
        self._version = -1

    def update(self, pose, scan180: Optional[np.ndarray] = None) -> np.ndarray:
        """The waypoint (2,) in the odometry frame for the odometry pose ``pose``; ``scan180``: the
        binned scan (m) for the blocked rule, or None. PlanningError if there is no plan (no map yet,
        an unreachable goal)."""
        pl = self.planning
        if pl.planner is None:
            raise PlanningError("no map yet")
        p = pl.map_to_odom.pose_to_map(pose)
        if self.follower is None or self._version != pl.version:
            version, follower = pl.version, RouteFollower(pl.planner, self.goal_map, pl.rules)
            try:
                follower.start(p)
            except PlanningError:
                if self.follower is None:
                    raise
                follower = self.follower  # no plan on the new map: keep the old plan (as RouteFollower's replans)
            self.follower, self._version = follower, version
        return pl.map_to_odom.point_to_odom(self.follower.update(p, scan180))

    def done(self, pose) -> bool:
        """Within eta_delta (0.3 m) of the goal, having followed the plan to it."""
        if self.follower is None:
            return False
        return self.follower.done(self.planning.map_to_odom.pose_to_map(pose), ETA_DELTA)

    def remaining(self) -> float:
        f = self.follower
        return math.nan if f is None else max(0.0, f.length - f.s)
