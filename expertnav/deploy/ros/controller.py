"""The ROS node's logic without ROS: latest inputs, staleness, goal latching, the policy call.

:class:`Controller` is fed by the node's subscriber callbacks (any thread) and stepped by its
timer at the control rate (10 Hz, the simulator's dt). Each :meth:`Controller.step` returns a
:class:`ControlOutput`: the command to publish, whether the goal is reached, and a status. The
command is zero (stop) whenever:

- there is no goal (``idle``), or the goal is reached (``goal reached``: delta < 0.3 m; latched
  until a new goal or path arrives). A path (:meth:`Controller.set_path`, a ``nav_msgs/Path``)
  replaces the goal: the policy is handed the waypoint of a
  :class:`~expertnav.deploy.pathfollow.PathFollower` and the goal is the path's last pose, reached
  by the same rule once the path is driven; an empty path is no goal (``idle: empty path``);
- with map planning (``map_planning``, :class:`expertnav.deploy.ros.mapplan.MapPlanning`) the
  goal is planned to on the latest map and the plan followed (``waiting: no map`` until a map
  came; ``refused: no plan`` while none joins the robot to the goal, tried again every second);
- no scan or no odometry has arrived yet (``waiting``), or the latest one arrived more than
  ``stale_s`` ago (``stale``). Ages are measured with the controller's clock on arrival
  (``time.monotonic``), not from message stamps, so unsynchronised robot clocks do not matter;
- the goal's (or path's) frame is not the odometry's frame, or it has a frame and the odometry
  none (``refused: goal frame``, ``refused: path frame``: this node does no tf lookups; send it in
  the odometry frame, or leave its ``frame_id`` empty; with map planning a goal may also be in
  the map's frame);
- an obstacle is closer than 0.3 m (``stop: obstacle``; :class:`expertnav.deploy.runtime.ObstacleTooClose`:
  a collision in training, so the policy never acted there; drive the robot clear by hand);
- the runtime refuses the inputs (:class:`expertnav.deploy.runtime.UnusableInput`: ``refused``);
- :meth:`Controller.step` raises (a broken policy): the node sends zero, and the next
  observation's last command is zero as well.

Otherwise it is the policy's (v, w) (``driving``). The last command handed to the observation,
(v_{t-1}, w_{t-1}), is the controller's own previous output (what was sent), zero after a stop.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
import warnings
from typing import Any, Callable, Optional

import numpy as np

from expertnav.core.constants import DT
from expertnav.deploy.pathfollow import DEFAULT_LOOKAHEAD, PathFollower
from expertnav.deploy.runtime import ObstacleTooClose, UnusableInput, binned_scan

RETRY_PLAN_S = 1.0  #: s between two tries to plan a goal that could not be planned (map planning)


@dataclasses.dataclass(frozen=True)
class ControlOutput:
    """One control tick: command (m/s, rad/s), goal flag, status (a short stable string such as
    ``driving``, ``idle: no goal``, ``stale: scan``, ``refused: ...``) and a detail line."""

    v: float
    w: float
    goal_reached: bool
    status: str
    detail: str = ""

    @property
    def stopped(self) -> bool:
        return self.v == 0.0 and self.w == 0.0


class Controller:
    """Holds the latest inputs and turns them into commands (see the module doc).

    ``policy``: an :class:`expertnav.deploy.runtime.Policy` (anything with its ``act`` and
    ``goal_reached``). ``clock``: seconds, monotonic (for tests). ``lookahead``: m, the waypoint's
    distance along a path. ``map_planning``: a :class:`~expertnav.deploy.ros.mapplan.MapPlanning`
    to plan goals on (None: goals are driven to straight).
    """

    def __init__(self, policy: Any, stale_s: float = 0.5, clock: Callable[[], float] = time.monotonic,
                 over_range_free: bool = False, lookahead: float = DEFAULT_LOOKAHEAD,
                 map_planning: Any = None) -> None:
        if not stale_s > 0:
            raise ValueError(f"stale_s must be > 0, got {stale_s}")
        if not (isinstance(lookahead, (int, float)) and math.isfinite(lookahead) and lookahead >= 0):
            raise ValueError(f"lookahead must be a distance >= 0 m, got {lookahead}")
        self.lookahead = float(lookahead)
        self.map_planning = map_planning
        self._route: Any = None  # a PathFollower or a MapRoute: the goal is its end
        self._route_kind = ""  # "path" or "map"
        self._plan_failed_t, self._plan_error = -math.inf, ""
        self.policy = policy
        self.stale_s = float(stale_s)
        self.over_range_free = bool(over_range_free)
        self.clock = clock
        self._lock = threading.Lock()
        self._scan: Optional[tuple[Any, float, float, dict]] = None
        self._scan_t = -math.inf
        self._pose: Optional[tuple[float, float, float]] = None
        self._pose_frame = ""
        self._pose_t = -math.inf
        self._goal: Optional[tuple[float, float]] = None
        self._goal_frame = ""
        self._reached = False
        self.last_cmd = (0.0, 0.0)

    # ------------------------------------------------------------------ inputs (any thread)
    def update_scan(self, ranges: Any, angle_min: float, angle_increment: float, *, angle_max: Optional[float] = None,
                    range_min: Optional[float] = None, range_max: Optional[float] = None,
                    t: Optional[float] = None) -> None:
        """A LaserScan's fields. Checked only when the next command is computed."""
        kw = {"angle_max": angle_max, "range_min": range_min, "range_max": range_max}
        with self._lock:
            self._scan = (ranges, angle_min, angle_increment, kw)  # validated by the runtime
            self._scan_t = self.clock() if t is None else t

    def update_odom(self, x: float, y: float, yaw: float, frame: str = "", t: Optional[float] = None) -> None:
        """The robot's pose (m, m, rad) in ``frame`` (the odometry's ``header.frame_id``)."""
        with self._lock:
            self._pose = (float(x), float(y), float(yaw))
            self._pose_frame = frame or ""
            self._pose_t = self.clock() if t is None else t

    def set_goal(self, x: float, y: float, frame: str = "") -> None:
        """A new goal (m) in ``frame``; replaces any path and clears the reached latch. With map
        planning it is planned to at the next step."""
        with self._lock:
            self._goal = (float(x), float(y))
            self._goal_frame = frame or ""
            self._reached = False
            self._route, self._route_kind = None, "map" if self.map_planning is not None else ""
            self._plan_failed_t = -math.inf

    def set_path(self, points: Any, frame: str = "") -> None:
        """A new path: ``points`` (K, 2) [x, y] (m) in ``frame``; its last point is the goal. An
        empty path clears the goal (the planner found none: stop). ValueError for points that are
        not finite (K, 2) numbers."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2) if np.size(points) else np.zeros((0, 2))
        follower = PathFollower(pts, self.lookahead) if len(pts) else None
        with self._lock:
            self._reached = False
            if follower is None:
                self._goal, self._route, self._route_kind = None, None, "empty"
                return
            self._goal = (float(pts[-1, 0]), float(pts[-1, 1]))
            self._goal_frame = frame or ""
            self._route, self._route_kind = follower, "path"

    def clear_goal(self) -> None:
        with self._lock:
            self._goal = None
            self._route, self._route_kind = None, ""
            self._reached = False

    @property
    def goal(self) -> Optional[tuple[float, float]]:
        return self._goal

    # ------------------------------------------------------------------ the control tick
    def step(self, t: Optional[float] = None) -> ControlOutput:
        """Compute this tick's command (never raises for bad inputs: they stop the robot)."""
        with self._lock:
            now = self.clock() if t is None else t
            try:
                out = self._decide(now)
            except BaseException:  # the node then sends zero: the next observation must say so
                self.last_cmd = (0.0, 0.0)
                raise
            self.last_cmd = (out.v, out.w)
            return out

    def _stop(self, status: str, detail: str = "", reached: bool = False) -> ControlOutput:
        return ControlOutput(0.0, 0.0, reached, status, detail)

    def _decide(self, now: float) -> ControlOutput:
        if self._goal is None:
            return self._stop("idle: empty path" if self._route_kind == "empty" else "idle: no goal")
        if self._reached:
            return self._stop("goal reached", reached=True)
        if self._pose is None:
            return self._stop("waiting: no odometry")
        if self._scan is None:
            return self._stop("waiting: no scan")
        age_pose, age_scan = now - self._pose_t, now - self._scan_t
        if age_pose > self.stale_s:
            return self._stop("stale: odometry", f"last odometry {age_pose:.2f} s ago (limit {self.stale_s} s)")
        if age_scan > self.stale_s:
            return self._stop("stale: scan", f"last scan {age_scan:.2f} s ago (limit {self.stale_s} s)")
        if self._route_kind == "map" and self.map_planning.planner is None:
            return self._stop("waiting: no map")
        what = "path" if self._route_kind == "path" else "goal"
        map_frame = self.map_planning.frame if self._route_kind == "map" else None
        if self._goal_frame and self._goal_frame.lstrip("/") not in (self._pose_frame.lstrip("/"), map_frame):
            return self._stop(f"refused: {what} frame",
                              f"{what} frame {self._goal_frame!r} is not the odometry frame {self._pose_frame!r}"
                              + (f" nor the map frame {map_frame!r}" if map_frame else ""))
        ranges, a0, inc, kw = self._scan
        if self.over_range_free:
            kw = dict(kw, over_range_free=True)
        target = self._goal
        try:
            if self._route_kind == "map":
                planned = self._plan_step(now, ranges, a0, inc, kw)
                if isinstance(planned, ControlOutput):
                    return planned
                target = planned
            elif self._route is not None:
                target = tuple(self._route.update(self._pose))
            reached = (self._route.done(self._pose) if self._route is not None
                       else self.policy.goal_reached(self._pose, self._goal))
            if reached:
                self._reached = True
                return self._stop("goal reached", reached=True)
            v, w = self.policy.act(ranges, a0, inc, self._pose, target, self.last_cmd, **kw)
        except ObstacleTooClose as e:
            return self._stop("stop: obstacle", str(e))
        except UnusableInput as e:
            return self._stop("refused: unusable input", str(e))
        if self._route is not None:
            return ControlOutput(v, w, False, "driving", f"{what} {self._route.remaining():.2f} m left, waypoint "
                                                         f"({target[0]:.2f}, {target[1]:.2f})")
        dx, dy = self._goal[0] - self._pose[0], self._goal[1] - self._pose[1]
        return ControlOutput(v, w, False, "driving", f"goal {math.hypot(dx, dy):.2f} m away")

    def _plan_step(self, now: float, ranges, a0, inc, kw) -> Any:
        """Map planning: the waypoint (x, y) in the odometry frame, or the stop to send (no map,
        no plan: tried again after :data:`RETRY_PLAN_S`)."""
        from expertnav.core.planning import PlanningError  # map planning needs the planner (train extra)

        mp = self.map_planning
        if self._route is None or self._route.follower is None:
            if now - self._plan_failed_t < RETRY_PLAN_S:
                return self._stop("refused: no plan", self._plan_error)
        try:
            if self._route is None:
                self._route = mp.route(self._goal, self._goal_frame, self._pose_frame)
            try:
                scan180 = binned_scan(ranges, a0, inc, **kw)
            except UnusableInput:
                scan180 = None  # the policy call says why
            return tuple(self._route.update(self._pose, scan180))
        except (PlanningError, ValueError) as e:
            self._plan_failed_t, self._plan_error = now, str(e)
            return self._stop("refused: no plan", str(e))


# ----------------------------------------------------------------------------- conversions
def yaw_from_quaternion(q: Any) -> float:
    """Heading (rad) of a quaternion with fields x, y, z, w (rotation about z).

    The formula holds for any non-zero length (w^2 + x^2 - y^2 - z^2 in place of 1 - 2(y^2 + z^2)),
    so a slightly unnormalised quaternion gives its true heading; a zero or non-finite one raises
    ValueError (the node then stops: an odometry that gives no heading is no odometry)."""
    x, y, z, w = float(q.x), float(q.y), float(q.z), float(q.w)
    n2 = x * x + y * y + z * z + w * w
    if not (math.isfinite(n2) and n2 > 1e-12):
        raise ValueError(f"odometry orientation is not a rotation: quaternion (x, y, z, w) = {(x, y, z, w)}")
    return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


def scan_fields(msg: Any, yaw_offset: float = 0.0) -> dict:
    """LaserScan -> keyword arguments of :meth:`Controller.update_scan`. ``yaw_offset`` (rad) is
    the lidar's heading in the robot frame (``~scan_yaw_offset``: pi for a lidar mounted facing
    backwards); it is added to the message's angles."""
    return dict(ranges=msg.ranges, angle_min=msg.angle_min + yaw_offset, angle_increment=msg.angle_increment,
                angle_max=msg.angle_max + yaw_offset, range_min=msg.range_min, range_max=msg.range_max)


def odom_fields(msg: Any) -> dict:
    """Odometry -> keyword arguments of :meth:`Controller.update_odom` (x, y, yaw, frame)."""
    p = msg.pose.pose
    return dict(x=p.position.x, y=p.position.y, yaw=yaw_from_quaternion(p.orientation), frame=msg.header.frame_id)


def goal_fields(msg: Any) -> dict:
    """PoseStamped -> keyword arguments of :meth:`Controller.set_goal` (x, y, frame)."""
    return dict(x=msg.pose.position.x, y=msg.pose.position.y, frame=msg.header.frame_id)


def path_fields(msg: Any) -> dict:
    """nav_msgs/Path -> keyword arguments of :meth:`Controller.set_path`: ``points`` (K, 2) and
    ``frame`` (the path's ``header.frame_id``, else its first pose's)."""
    pts = np.array([(p.pose.position.x, p.pose.position.y) for p in msg.poses], dtype=np.float64).reshape(-1, 2)
    frame = msg.header.frame_id or (msg.poses[0].header.frame_id if len(msg.poses) else "")
    return dict(points=pts, frame=frame)


# ----------------------------------------------------------------------------- what the nodes publish
STOP_HOLD_S = 1.0  #: after a stop, zero commands are sent for this long (s), then none until driving again


class StopGate:
    """Which ticks publish their command: every driving tick, and the first ``hold_ticks`` of each
    stretch of stops. Then the node goes quiet, so that teleop (or a twist_mux input of lower
    priority) can drive the robot while expertnav is idle, stale or refused."""

    def __init__(self, hold_ticks: int) -> None:
        self.hold_ticks = int(hold_ticks)
        self._stopped_for = 0

    def send(self, out: ControlOutput) -> bool:
        if not out.stopped:
            self._stopped_for = 0
            return True
        self._stopped_for += 1
        return self._stopped_for <= self.hold_ticks


@dataclasses.dataclass(frozen=True)
class Tick:
    """What a node publishes at one timer tick: ``out`` (its ``goal_reached`` on the goal topic
    every tick), the command when ``send_cmd``, and ``status`` (the status line) when it changed."""

    out: ControlOutput
    send_cmd: bool
    status: Optional[str]


class NodeLoop:
    """A node's timer tick without the transport: steps the :class:`Controller` (a raising policy
    is a stop with status ``error``: the robot must not keep the last command), gates the command
    with :class:`StopGate` (zeros for :data:`STOP_HOLD_S`, then none) and reports status changes."""

    def __init__(self, ctrl: Controller, rate: float) -> None:
        self.ctrl = ctrl
        self.gate = StopGate(hold_ticks=max(1, int(round(rate * STOP_HOLD_S))))
        self._last_status: Optional[str] = None

    def tick(self) -> Tick:
        try:
            out = self.ctrl.step()
        except Exception as e:
            out = ControlOutput(0.0, 0.0, False, "error", repr(e))
        status = None
        if out.status != self._last_status:
            status = out.status if not out.detail else f"{out.status} ({out.detail})"
            self._last_status = out.status
        return Tick(out, self.gate.send(out), status)


def check_node_options(rate: float, stale_s: float) -> None:
    """The timing options both nodes take: ValueError for a rate or staleness that is not a number
    > 0; a warning for a rate other than the simulator's 1 / dt = 10 Hz (the policy was trained at
    that step)."""
    if not (isinstance(rate, (int, float)) and rate > 0 and math.isfinite(rate)):
        raise ValueError(f"rate must be > 0 Hz, got {rate}")
    if not (isinstance(stale_s, (int, float)) and stale_s > 0):
        raise ValueError(f"stale must be > 0 s, got {stale_s}")
    if abs(rate - 1.0 / DT) > 1e-9:
        warnings.warn(f"rate {rate} Hz: the policy was trained at {1.0 / DT:g} Hz (dt = {DT} s); its "
                      "commands assume that step", stacklevel=3)


def check_lookahead(lookahead: Any) -> float:
    """The waypoint's distance along a path (m) as a float; ValueError unless finite and >= 0."""
    d = float(lookahead)
    if not (math.isfinite(d) and d >= 0):
        raise ValueError(f"lookahead must be a distance >= 0 m, got {lookahead}")
    return d


def parse_map_to_odom(value: Any) -> tuple[float, float, float]:
    """``map_to_odom`` as three floats (x, y m, yaw rad: the odometry frame's origin in the map
    frame); ValueError naming it otherwise."""
    try:
        v = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        v = ()
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise ValueError(f"map_to_odom must be three finite numbers [x, y, yaw] (m, m, rad), got {value!r}")
    return v


def check_scan_yaw_offset(yaw: Any) -> float:
    """The lidar's heading in the robot frame as a float (rad); ValueError unless finite."""
    y = float(yaw)
    if not math.isfinite(y):
        raise ValueError(f"scan_yaw_offset must be a finite angle in rad, got {yaw}")
    return y
