"""The ROS node's logic without ROS: latest inputs, staleness, goal latching, the policy call.

:class:`Controller` is fed by the node's subscriber callbacks (any thread) and stepped by its
timer at the control rate (10 Hz, the simulator's dt). Each :meth:`Controller.step` returns a
:class:`ControlOutput`: the command to publish, whether the goal is reached, and a status. The
command is zero (stop) whenever:

- there is no goal (``idle``), or the goal is reached (``goal reached``: delta < 0.3 m; latched
  until a new goal arrives);
- no scan or no odometry has arrived yet (``waiting``), or the latest one arrived more than
  ``stale_s`` ago (``stale``). Ages are measured with the controller's clock on arrival
  (``time.monotonic``), not from message stamps, so unsynchronised robot clocks do not matter;
- the goal's frame is not the odometry's frame, or the goal has a frame and the odometry none
  (``refused``: this node does no tf lookups; send the goal in the odometry frame, or leave its
  ``frame_id`` empty);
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

from expertnav.core.constants import DT
from expertnav.deploy.runtime import ObstacleTooClose, UnusableInput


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
    ``goal_reached``). ``clock``: seconds, monotonic (for tests).
    """

    def __init__(self, policy: Any, stale_s: float = 0.5, clock: Callable[[], float] = time.monotonic,
                 over_range_free: bool = False) -> None:
        if not stale_s > 0:
            raise ValueError(f"stale_s must be > 0, got {stale_s}")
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
        """A new goal (m) in ``frame``; clears the reached latch."""
        with self._lock:
            self._goal = (float(x), float(y))
            self._goal_frame = frame or ""
            self._reached = False

    def clear_goal(self) -> None:
        with self._lock:
            self._goal = None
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
            return self._stop("idle: no goal")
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
        if self._goal_frame and self._goal_frame.lstrip("/") != self._pose_frame.lstrip("/"):
            return self._stop("refused: goal frame",
                              f"goal frame {self._goal_frame!r} is not the odometry frame {self._pose_frame!r}")
        try:
            if self.policy.goal_reached(self._pose, self._goal):
                self._reached = True
                return self._stop("goal reached", reached=True)
            ranges, a0, inc, kw = self._scan
            if self.over_range_free:
                kw = dict(kw, over_range_free=True)
            v, w = self.policy.act(ranges, a0, inc, self._pose, self._goal, self.last_cmd, **kw)
        except ObstacleTooClose as e:
            return self._stop("stop: obstacle", str(e))
        except UnusableInput as e:
            return self._stop("refused: unusable input", str(e))
        dx, dy = self._goal[0] - self._pose[0], self._goal[1] - self._pose[1]
        return ControlOutput(v, w, False, "driving", f"goal {math.hypot(dx, dy):.2f} m away")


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


def check_scan_yaw_offset(yaw: Any) -> float:
    """The lidar's heading in the robot frame as a float (rad); ValueError unless finite."""
    y = float(yaw)
    if not math.isfinite(y):
        raise ValueError(f"scan_yaw_offset must be a finite angle in rad, got {yaw}")
    return y
