"""The ROS 2 node (rclpy): messages in and out of a :class:`~expertnav.deploy.ros.controller.Controller`.

``expertnav ros2 run --policy P [--ros-args ...]`` (P: an ``.onnx`` file from ``expertnav export``,
``pretrained``, a ``.pt`` checkpoint or a run folder) calls :func:`run_node`. It behaves as the ROS 1 node
(:mod:`expertnav.deploy.ros.node`: the same controller, stop gate and conversions) in ROS 2's
conventions. Topic names are relative (remap them: ``--ros-args -r scan:=/front/scan``):

================= ========================================== ======================================
``scan``          sensor_msgs/LaserScan, in                  sensor-data QoS (best effort, depth 5)
``odom``          nav_msgs/Odometry, in                      sensor-data QoS
``goal_pose``     geometry_msgs/PoseStamped, in              reliable, volatile, depth 1 (RViz2, Nav2)
``plan``          nav_msgs/Path, in (a path to follow)       reliable, volatile, depth 1 (Nav2's planner)
``map``           nav_msgs/OccupancyGrid, in (``plan_on_map``) reliable, transient local, depth 1 (map_server)
``cmd_vel``       geometry_msgs/Twist or TwistStamped, out   reliable, volatile, depth 1; at ``rate`` (*)
``~/goal_reached`` std_msgs/Bool, out every tick             reliable, transient local (latched)
``~/status``      std_msgs/String, out on change             reliable, transient local (latched)
================= ========================================== ======================================

(*) while driving; after a stop, zeros for ``STOP_HOLD_S`` = 1 s, then nothing until it drives
again (teleop or twist_mux may take over). Best-effort subscriptions match reliable and
best-effort publishers alike, so any lidar or odometry driver connects.

Parameters (:data:`PARAMETERS`; read only: set them at start with ``-p name:=value`` or
``--params-file``; the CLI's options, when given, override them): ``rate`` (Hz, 10), ``stale``
(s, 0.5), ``scan_yaw_offset`` (rad, 0), ``over_range_is_free`` (false), ``cmd_vel_stamped``
(false: Twist; true: TwistStamped, Nav2's default since Jazzy), ``base_frame`` (``base_link``:
the TwistStamped's ``frame_id``), ``lookahead`` (m, 1.0: the waypoint's distance along a path),
``plan_on_map`` (false: a goal is driven to straight; true: planned on ``map``) and
``map_to_odom`` ([x, y, yaw] of the odometry frame in the map frame, [0, 0, 0]; see
:mod:`expertnav.deploy.ros.mapplan`).

Shutdown: rclpy's own SIGINT handler shuts the context down *before* any on_shutdown callback
runs, and a publisher of a shut-down context cannot publish, so a zero sent then never leaves.
This node installs its own SIGINT / SIGTERM handlers (``SignalHandlerOptions.NO``): the spin loop
ends, the zero command is published and waited for (``wait_for_all_acked``, reliable
subscribers), and only then is the context shut down.
"""

from __future__ import annotations

import dataclasses
import signal
import threading
import warnings
from typing import Any, Optional, Sequence

from expertnav.deploy.ros.controller import (Controller, NodeLoop, check_node_options, check_scan_yaw_offset,
                                             goal_fields, odom_fields, path_fields, scan_fields)


@dataclasses.dataclass(frozen=True)
class Param:
    name: str
    default: Any
    description: str


#: The node's ROS 2 parameters (declared read only; numbers accept integers, e.g. ``rate:=10``).
PARAMETERS = (
    Param("rate", 10.0, "control rate, Hz; the policy was trained at 10 Hz (the simulator's dt = 0.1 s)"),
    Param("stale", 0.5, "scan or odometry older than this (s, by arrival) stops the robot"),
    Param("scan_yaw_offset", 0.0, "the lidar's heading in the robot frame, rad (pi: mounted facing backwards)"),
    Param("over_range_is_free", False, "finite ranges above range_max mean no return (10 m) instead of invalid"),
    Param("cmd_vel_stamped", False, "publish cmd_vel as geometry_msgs/TwistStamped (Nav2's default since Jazzy) "
                                    "instead of Twist"),
    Param("base_frame", "base_link", "frame_id of TwistStamped commands (the robot's base frame)"),
    Param("lookahead", 1.0, "m along the path (plan, or the node's own plan on map) to the policy's waypoint"),
    Param("plan_on_map", False, "plan goals on the map topic's OccupancyGrid and follow the plan"),
    Param("map_to_odom", [0.0, 0.0, 0.0], "the odometry frame's origin in the map frame: x, y (m), yaw (rad)"),
)
_NUMERIC = {"rate", "stale", "scan_yaw_offset", "lookahead"}
SHUTDOWN_ACK_S = 1.0  #: how long the zero command on shutdown waits for reliable subscribers' acks


def _qos():
    """(sensor data, goal, command, latched) QoS profiles."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

    goal = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
    cmd = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return qos_profile_sensor_data, goal, cmd, latched  # a path: goal's QoS; the map: latched


class ExpertnavNode:
    """The rclpy node and its publishers and subscriptions (built, not spinning).

    ``policy``: a :class:`expertnav.deploy.runtime.Policy`. ``overrides``: parameter values that win
    over ``--ros-args -p`` (the CLI's options). ``context``: the rclpy context to build it in."""

    def __init__(self, policy: Any, *, context: Any, node_name: str = "expertnav",
                 overrides: Optional[dict] = None) -> None:
        from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
        from nav_msgs.msg import OccupancyGrid, Odometry, Path
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from sensor_msgs.msg import LaserScan
        from std_msgs.msg import Bool, String

        self._Twist, self._TwistStamped, self._Bool, self._String = Twist, TwistStamped, Bool, String
        overrides = {k: v for k, v in (overrides or {}).items() if v is not None}
        unknown = set(overrides) - {p.name for p in PARAMETERS}
        if unknown:
            raise ValueError(f"unknown parameters {sorted(unknown)}")
        node = Node(node_name, context=context,
                    parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        self.node = node
        try:
            par = self._declare(node)
        except ValueError:
            node.destroy_node()
            raise
        for w in par.pop("_warnings"):
            node.get_logger().warning(w)
        self.rate, self.stale, self.scan_yaw_offset = par["rate"], par["stale"], par["scan_yaw_offset"]
        self.over_range_free, self.stamped, self.base_frame = (par["over_range_is_free"], par["cmd_vel_stamped"],
                                                               par["base_frame"])

        self.policy = policy
        self.map_planning = None
        if par["plan_on_map"]:
            from expertnav.deploy.ros.mapplan import MapPlanning  # the planner: scikit-image (train extra)

            self.map_planning = MapPlanning(par["map_to_odom"], lookahead=par["lookahead"])
        self.ctrl = Controller(policy, stale_s=self.stale, over_range_free=self.over_range_free,
                               lookahead=par["lookahead"], map_planning=self.map_planning)
        self.loop = NodeLoop(self.ctrl, self.rate)
        sensor, goal_qos, cmd_qos, latched = _qos()
        self.cmd_type = TwistStamped if self.stamped else Twist
        self.pub_cmd = node.create_publisher(self.cmd_type, "cmd_vel", cmd_qos)
        self.pub_reached = node.create_publisher(Bool, "~/goal_reached", latched)
        self.pub_status = node.create_publisher(String, "~/status", latched)
        node.create_subscription(LaserScan, "scan", self._on_scan, sensor)
        node.create_subscription(Odometry, "odom", self._on_odom, sensor)
        node.create_subscription(PoseStamped, "goal_pose", self._on_goal, goal_qos)
        node.create_subscription(Path, "plan", self._on_path, goal_qos)
        if self.map_planning is not None:
            node.create_subscription(OccupancyGrid, "map", self._on_map, latched)
        self._ticks = 0
        self._warned_types: set[str] = set()
        self.timer = node.create_timer(1.0 / self.rate, self.tick)
        log = node.get_logger()
        log.info(f"policy {policy.path} ({policy.backend}), {self.rate:g} Hz, stale after {self.stale:g} s")
        from expertnav.deploy.policies import provenance_line

        if provenance_line(policy):
            log.info(f"policy {provenance_line(policy)}")
        log.info(f"scan yaw offset {self.scan_yaw_offset:.4f} rad, over-range readings "
                 f"{'free (no return)' if self.over_range_free else 'invalid'}; {self.pub_cmd.topic_name} as "
                 f"{'TwistStamped (frame ' + repr(self.base_frame) + ')' if self.stamped else 'Twist'}")
        log.info(f"paths on {node.resolve_topic_name('plan')} in the odometry frame, waypoint {par['lookahead']:g} m "
                 "ahead; " + (f"goals planned on {node.resolve_topic_name('map')} (map_to_odom "
                              f"{par['map_to_odom']})" if self.map_planning is not None
                              else "goals driven to straight (plan_on_map false)"))

    @staticmethod
    def _declare(node) -> dict:
        """Declare :data:`PARAMETERS` (read only) and return their checked values; ValueError naming
        the parameter for a value of the wrong type or out of range."""
        from rcl_interfaces.msg import ParameterDescriptor
        from rclpy.exceptions import ParameterException

        from expertnav.deploy.ros.controller import check_lookahead, parse_map_to_odom

        par = {}
        for p in PARAMETERS:
            numeric = p.name in _NUMERIC
            try:
                node.declare_parameter(p.name, p.default, ParameterDescriptor(
                    description=p.description, read_only=True, dynamic_typing=numeric or p.name == "map_to_odom"))
            except ParameterException as e:  # a value of another type than the default's
                kind = "true or false" if isinstance(p.default, bool) else "a string"
                raise ValueError(f"ROS 2 parameter {p.name} must be {kind} ({e})") from None
            v = node.get_parameter(p.name).value
            if p.name == "map_to_odom":
                try:
                    v = parse_map_to_odom(v)
                except ValueError as e:
                    raise ValueError(f"ROS 2 parameter {e}") from None
            if numeric and (isinstance(v, bool) or not isinstance(v, (int, float))):
                raise ValueError(f"ROS 2 parameter {p.name} must be a number, got {v!r}")
            par[p.name] = float(v) if numeric else v
        with warnings.catch_warnings(record=True) as warned:
            warnings.simplefilter("always")
            try:
                check_node_options(par["rate"], par["stale"])
                check_scan_yaw_offset(par["scan_yaw_offset"])
                check_lookahead(par["lookahead"])
            except ValueError as e:
                raise ValueError(f"ROS 2 parameter {e}") from None
        par["_warnings"] = [str(w.message) for w in warned]
        return par

    # ------------------------------------------------------------------ inputs
    def _on_scan(self, msg) -> None:
        self.ctrl.update_scan(**scan_fields(msg, self.scan_yaw_offset))

    def _on_odom(self, msg) -> None:
        try:
            self.ctrl.update_odom(**odom_fields(msg))
        except ValueError as e:  # no heading: drop it, so the odometry goes stale and the robot stops
            self.node.get_logger().warning(f"odometry dropped: {e}", throttle_duration_sec=5.0)

    def _on_goal(self, msg) -> None:
        g = goal_fields(msg)
        self.ctrl.set_goal(**g)
        self.node.get_logger().info(f"new goal ({g['x']:.2f}, {g['y']:.2f}) in frame {g['frame']!r}")

    def _on_path(self, msg) -> None:
        f = path_fields(msg)
        try:
            self.ctrl.set_path(**f)
        except ValueError as e:  # NaN in a pose: keep nothing of it (the robot stops: no goal)
            self.ctrl.clear_goal()
            self.node.get_logger().warning(f"path refused: {e}")
            return
        n = len(f["points"])
        self.node.get_logger().info(f"new path of {n} poses in frame {f['frame']!r}"
                                    + (f" to ({f['points'][-1, 0]:.2f}, {f['points'][-1, 1]:.2f})" if n else
                                       ": empty, stopping"))

    def _on_map(self, msg) -> None:
        """Convert here; the planner's costs (a clearance transform of the whole map) in a thread,
        so that the control timer does not wait for them."""
        from expertnav.deploy.ros.mapplan import grid_from_message

        try:
            grid = grid_from_message(msg)
        except ValueError as e:
            self.node.get_logger().warning(f"map refused: {e}")
            return
        frame = msg.header.frame_id
        h, w = grid.shape
        self.node.get_logger().info(f"map {w} x {h} cells at {grid.resolution:g} m in frame {frame!r}")
        threading.Thread(target=self._set_map, args=(grid, frame), daemon=True).start()

    def _set_map(self, grid, frame: str) -> None:
        try:
            self.map_planning.set_map(grid, frame)
        except Exception as e:  # noqa: BLE001 - a thread's error would only print; the node keeps the old map
            self.node.get_logger().error(f"map refused: {e!r}")

    # ------------------------------------------------------------------ outputs
    def command(self, v: float, w: float):
        """A Twist or TwistStamped (stamped now, in ``base_frame``) with (v, w)."""
        t = self._Twist()
        t.linear.x, t.angular.z = float(v), float(w)
        if not self.stamped:
            return t
        m = self._TwistStamped()
        m.header.stamp = self.node.get_clock().now().to_msg()
        m.header.frame_id = self.base_frame
        m.twist = t
        return m

    def tick(self) -> None:
        t = self.loop.tick()
        if t.send_cmd:
            self.pub_cmd.publish(self.command(t.out.v, t.out.w))
        self.pub_reached.publish(self._Bool(data=t.out.goal_reached))
        if t.status is not None:
            self.pub_status.publish(self._String(data=t.status))
            self.node.get_logger().info(t.status)
        self._ticks += 1
        if self._ticks % max(1, int(round(self.rate))) == 1:  # about once a second
            self._check_cmd_subscribers()

    def _check_cmd_subscribers(self) -> None:
        """Warn (once per type) about a cmd_vel subscriber of the other type: DDS does not connect
        them, so the robot would never move (Nav2 on Jazzy and ros2_control expect TwistStamped)."""
        ours = "geometry_msgs/msg/" + self.cmd_type.__name__
        for info in self.node.get_subscriptions_info_by_topic(self.pub_cmd.topic_name):
            if info.topic_type != ours and info.topic_type not in self._warned_types:
                if info.node_name.startswith("_NODE_NAME_UNKNOWN"):
                    continue  # discovery has the endpoint but not yet its node: name it at the next check
                self._warned_types.add(info.topic_type)
                flag = "true" if info.topic_type.endswith("TwistStamped") else "false"
                self.node.get_logger().warning(
                    f"{info.node_namespace.rstrip('/')}/{info.node_name} subscribes to {self.pub_cmd.topic_name} "
                    f"as {info.topic_type}, this node publishes {ours}: they do not connect; set "
                    f"-p cmd_vel_stamped:={flag}")

    def stop(self, ack_timeout_s: float = SHUTDOWN_ACK_S) -> bool:
        """Publish a zero command and wait until reliable subscribers acknowledged it (True) or
        ``ack_timeout_s`` passed (False)."""
        from rclpy.duration import Duration

        self.pub_cmd.publish(self.command(0.0, 0.0))
        self.pub_status.publish(self._String(data="stopped: shutdown"))
        return bool(self.pub_cmd.wait_for_all_acked(Duration(nanoseconds=int(ack_timeout_s * 1e9))))


class _Signals:
    """SIGINT / SIGTERM set an event (in place of rclpy's handlers, which shut the context down
    first); the previous handlers come back on exit. Outside the main thread: no handlers."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self.received: Optional[int] = None
        self._old: dict = {}

    def __enter__(self) -> "_Signals":
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                self._old[s] = signal.signal(s, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        self.received = signum
        self.event.set()

    def __exit__(self, *exc) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)


def run_node(policy: Any, *, rate: Optional[float] = None, stale_s: Optional[float] = None,
             scan_yaw_offset: Optional[float] = None, over_range_free: Optional[bool] = None,
             cmd_vel_stamped: Optional[bool] = None, lookahead: Optional[float] = None,
             plan_on_map: Optional[bool] = None, node_name: str = "expertnav",
             ros_args: Sequence[str] = (), stop_event: Optional[threading.Event] = None) -> None:
    """Run the node until SIGINT / SIGTERM (or ``stop_event``), then stop the robot and return.

    ``policy``: a path (:func:`expertnav.deploy.policies.load_policy`: an ``.onnx`` file, or a
    checkpoint / run folder where torch is installed) or a :class:`expertnav.deploy.runtime.Policy`.
    The keyword options, when not None, override the parameters of the same meaning (``stale_s``:
    ``stale``, ``over_range_free``: ``over_range_is_free``; ``lookahead``, ``plan_on_map``). ``ros_args``: ROS arguments
    (``--ros-args -r scan:=/lidar -p rate:=10.0 ...``), as after ``expertnav ros2 run ...``."""
    from expertnav.deploy.policies import load_policy
    from expertnav.deploy.ros2 import import_rclpy
    from expertnav.deploy.runtime import Policy

    rclpy = import_rclpy()
    from rclpy.context import Context
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    if rate is not None or stale_s is not None:  # fail before anything starts
        check_node_options(10.0 if rate is None else rate, 0.5 if stale_s is None else stale_s)
    if scan_yaw_offset is not None:
        check_scan_yaw_offset(scan_yaw_offset)
    pol = policy if isinstance(policy, Policy) else load_policy(policy)  # .onnx: no torch
    overrides = {"rate": None if rate is None else float(rate), "stale": None if stale_s is None else float(stale_s),
                 "scan_yaw_offset": None if scan_yaw_offset is None else float(scan_yaw_offset),
                 "over_range_is_free": over_range_free, "cmd_vel_stamped": cmd_vel_stamped,
                 "lookahead": None if lookahead is None else float(lookahead), "plan_on_map": plan_on_map}
    with _Signals() as sig:
        context = Context()
        rclpy.init(args=["expertnav", *ros_args], context=context,
                   signal_handler_options=SignalHandlerOptions.NO)
        node = executor = None
        try:
            node = ExpertnavNode(pol, context=context, node_name=node_name, overrides=overrides)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node.node)
            events = (sig.event,) if stop_event is None else (sig.event, stop_event)
            try:
                while not any(e.is_set() for e in events) and context.ok():
                    executor.spin_once(timeout_sec=0.05)
            except ExternalShutdownException:
                pass
            finally:  # a signal, or an error in a callback: stop the robot while the context is up
                if context.ok():
                    acked = node.stop()
                    why = signal.Signals(sig.received).name if sig.received else "asked" if any(
                        e.is_set() for e in events) else "error"
                    node.node.get_logger().info(
                        f"stopped ({why}): zero command sent"
                        f"{'' if acked else f', not acknowledged within {SHUTDOWN_ACK_S:g} s'}")
        finally:
            if executor is not None:
                executor.shutdown(timeout_sec=1.0)
            if node is not None:
                node.node.destroy_node()
            context.try_shutdown()
