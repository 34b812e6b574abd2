"""The ROS 1 node: messages in and out of a :class:`~expertnav.deploy.ros.controller.Controller`.

``expertnav ros run --policy P`` (P: an ``.onnx`` file from ``expertnav export``, ``pretrained``
(the package's own), a ``.pt`` checkpoint or a run folder) calls :func:`run_node`. Topics
(private parameters rename them):

========================== ============================= ===========================
``~scan_topic``            ``/scan``                     sensor_msgs/LaserScan, in
``~odom_topic``            ``/odom``                     nav_msgs/Odometry, in
``~goal_topic``            ``/move_base_simple/goal``    geometry_msgs/PoseStamped, in
``~path_topic``            ``/plan``                     nav_msgs/Path, in (a path to follow; move_base's
                                                         global plan: ``/move_base/NavfnROS/plan``)
``~map_topic``             ``/map``                      nav_msgs/OccupancyGrid, in (``~plan_on_map``)
``~cmd_topic``             ``/cmd_vel``                  geometry_msgs/Twist, out at ``rate`` Hz (*)
``~goal_reached_topic``    ``/expertnav/goal_reached``   std_msgs/Bool, out every tick (latched)
``~status_topic``          ``/expertnav/status``         std_msgs/String, out on change (latched)
========================== ============================= ===========================

(*) while driving; after a stop, zeros for ``STOP_HOLD_S`` = 1 s, then nothing until it drives
again, so that teleop can take over while the node is idle, stale or refused.

The scan frame is taken as the robot's base frame, turned by ``~scan_yaw_offset`` (rad, default
0; pi for a lidar facing backwards), and the goal must be in the odometry frame (no tf lookups).
``~over_range_is_free`` (default false) reads finite ranges above ``range_max`` as no return
instead of invalid (see :mod:`expertnav.deploy.runtime`). A path must be in the odometry frame;
the policy is handed the point ``~lookahead`` m (1.0) along it (:mod:`expertnav.deploy.pathfollow`).
With ``~plan_on_map`` (default false) goals are planned on the map and the plan followed, the
odometry frame placed in the map's by ``~map_to_odom`` ([x, y, yaw], default [0, 0, 0];
:mod:`expertnav.deploy.ros.mapplan`). The command is zero when inputs are stale
(older than ``stale_s``), when there is no goal or it is reached, when an obstacle is closer than
the collision threshold, and when the runtime refuses the inputs; see
:mod:`expertnav.deploy.ros.controller`. On shutdown (Ctrl-C, SIGTERM, rosnode kill) a zero Twist is sent.

rospy is Debian's (system Python); :func:`expertnav.deploy.ros.import_rospy` makes it importable from
the venv. Run a master first (``roscore``, or ``rosmaster --core``) and set ``ROS_MASTER_URI``.
"""

from __future__ import annotations

import os
import time
from typing import Any, Optional

# the conversions and the stop gate live in controller.py (shared with the ROS 2 node); re-exported here
from expertnav.deploy.ros.controller import (STOP_HOLD_S, ControlOutput, Controller, NodeLoop,  # noqa: F401
                                             StopGate, check_lookahead, check_node_options, check_scan_yaw_offset,
                                             goal_fields, odom_fields, parse_map_to_odom, path_fields, scan_fields,
                                             yaw_from_quaternion)


def _master_uri() -> str:
    try:
        import rosgraph

        return rosgraph.get_master_uri()
    except Exception:  # rosgraph comes with rospy; never let the error message fail
        return os.environ.get("ROS_MASTER_URI", "http://localhost:11311")


def _init_node(rospy: Any, node_name: str) -> None:
    """``rospy.init_node``, whose failures become one-line errors. Without a master it waits (rospy
    prints "Unable to register with master node") until Ctrl-C, and then raises ROSInitException:
    that becomes ``rospy.ROSInterruptException`` (a KeyboardInterrupt) naming the master, any other
    ROS error a RuntimeError."""
    try:
        rospy.init_node(node_name)
    except rospy.ROSException as e:
        master = _master_uri()
        if rospy.is_shutdown():  # Ctrl-C (or SIGTERM) while waiting for the master
            raise rospy.ROSInterruptException(
                f"no ROS master answered at {master}; start one (roscore, or rosmaster --core) "
                f"or point ROS_MASTER_URI at it") from None
        raise RuntimeError(f"the ROS node did not start: {e} (ROS master: {master})") from None


def run_node(policy: Any, rate: float = 10.0, stale_s: float = 0.5, node_name: str = "expertnav",
             scan_yaw_offset: Optional[float] = None, over_range_free: Optional[bool] = None,
             lookahead: Optional[float] = None, plan_on_map: Optional[bool] = None) -> None:
    """Run the node until ROS shuts down. ``policy``: a path (:func:`expertnav.deploy.policies.load_policy`:
    an ``.onnx`` file, or a checkpoint / run folder where torch is installed) or a
    :class:`expertnav.deploy.runtime.Policy`.
    ``scan_yaw_offset`` (rad) / ``over_range_free``: None reads the private parameters
    ``~scan_yaw_offset`` (default 0) / ``~over_range_is_free`` (default false); so do ``lookahead``
    (``~lookahead``, 1.0 m) and ``plan_on_map`` (``~plan_on_map``, false).

    With no master it waits for one; Ctrl-C then raises ``rospy.ROSInterruptException`` (a
    KeyboardInterrupt) naming the master URI (see :func:`_init_node`). A ``rate`` other than the
    simulator's 1 / dt = 10 Hz is allowed with a warning: the policy was trained at 10 Hz."""
    from expertnav.deploy.policies import load_policy, provenance_line
    from expertnav.deploy.ros import import_rospy
    from expertnav.deploy.runtime import Policy

    check_node_options(rate, stale_s)
    if scan_yaw_offset is not None:
        check_scan_yaw_offset(scan_yaw_offset)
    if lookahead is not None:
        check_lookahead(lookahead)
    pol = policy if isinstance(policy, Policy) else load_policy(policy)  # .onnx: no torch
    rospy = import_rospy()
    from geometry_msgs.msg import PoseStamped, Twist
    from nav_msgs.msg import OccupancyGrid, Odometry, Path
    from sensor_msgs.msg import LaserScan
    from std_msgs.msg import Bool, String

    _init_node(rospy, node_name)
    name = {k: rospy.get_param(f"~{k}_topic", d) for k, d in (
        ("scan", "/scan"), ("odom", "/odom"), ("goal", "/move_base_simple/goal"), ("cmd", "/cmd_vel"),
        ("path", "/plan"), ("map", "/map"),
        ("goal_reached", "/expertnav/goal_reached"), ("status", "/expertnav/status"))}
    yaw_offset = check_scan_yaw_offset(rospy.get_param("~scan_yaw_offset", 0.0) if scan_yaw_offset is None
                                       else scan_yaw_offset)
    if over_range_free is None:
        over_range_free = bool(rospy.get_param("~over_range_is_free", False))
    try:
        lookahead = check_lookahead(rospy.get_param("~lookahead", 1.0) if lookahead is None else lookahead)
        map_to_odom = parse_map_to_odom(rospy.get_param("~map_to_odom", [0.0, 0.0, 0.0]))
    except ValueError as e:
        raise ValueError(f"ROS parameter ~{e}") from None
    if plan_on_map is None:
        plan_on_map = bool(rospy.get_param("~plan_on_map", False))
    planning = None
    if plan_on_map:
        from expertnav.deploy.ros.mapplan import MapPlanning  # the planner: scikit-image (train extra)

        planning = MapPlanning(map_to_odom, lookahead=lookahead)
    ctrl = Controller(pol, stale_s=stale_s, over_range_free=over_range_free, lookahead=lookahead,
                      map_planning=planning)
    rospy.loginfo("expertnav: scan yaw offset %.4f rad, over-range readings %s", yaw_offset,
                  "free (no return)" if over_range_free else "invalid")

    pub_cmd = rospy.Publisher(name["cmd"], Twist, queue_size=1)
    pub_reached = rospy.Publisher(name["goal_reached"], Bool, queue_size=1, latch=True)
    pub_status = rospy.Publisher(name["status"], String, queue_size=1, latch=True)

    def stop_robot() -> None:
        # rospy closes every publisher before is_shutdown() turns true, so a zero sent after the
        # loop is dropped; shutdown hooks run before that. The pause lets it leave the socket.
        pub_cmd.publish(Twist())
        time.sleep(0.2)

    rospy.on_shutdown(stop_robot)

    def on_scan(msg):
        ctrl.update_scan(**scan_fields(msg, yaw_offset))

    def on_odom(msg):
        try:
            ctrl.update_odom(**odom_fields(msg))
        except ValueError as e:  # no heading: drop the message, so the odometry goes stale and the robot stops
            rospy.logwarn_throttle(5.0, f"expertnav: odometry dropped: {e}")

    def on_goal(msg):
        g = goal_fields(msg)
        ctrl.set_goal(**g)
        rospy.loginfo("expertnav: new goal (%.2f, %.2f) in frame %r", g["x"], g["y"], g["frame"])

    rospy.Subscriber(name["scan"], LaserScan, on_scan, queue_size=1)
    rospy.Subscriber(name["odom"], Odometry, on_odom, queue_size=1)
    def on_path(msg):
        f = path_fields(msg)
        try:
            ctrl.set_path(**f)
        except ValueError as e:  # NaN in a pose: keep nothing of it (the robot stops: no goal)
            ctrl.clear_goal()
            rospy.logwarn(f"expertnav: path refused: {e}")
            return
        n = len(f["points"])
        rospy.loginfo("expertnav: new path of %d poses in frame %r%s", n, f["frame"],
                      f" to ({f['points'][-1, 0]:.2f}, {f['points'][-1, 1]:.2f})" if n else ": empty, stopping")

    def on_map(msg):  # rospy runs each subscription's callbacks on its own thread: the timer does not wait
        from expertnav.deploy.ros.mapplan import grid_from_message

        try:
            grid = grid_from_message(msg)
        except ValueError as e:
            rospy.logwarn(f"expertnav: map refused: {e}")
            return
        rospy.loginfo("expertnav: map %d x %d cells at %g m in frame %r", grid.shape[1], grid.shape[0],
                      grid.resolution, msg.header.frame_id)
        planning.set_map(grid, msg.header.frame_id)

    rospy.Subscriber(name["goal"], PoseStamped, on_goal, queue_size=1)
    rospy.Subscriber(name["path"], Path, on_path, queue_size=1)
    if planning is not None:
        rospy.Subscriber(name["map"], OccupancyGrid, on_map, queue_size=1)
    rospy.loginfo("expertnav: paths on %s in the odometry frame, waypoint %g m ahead; %s", name["path"], lookahead,
                  f"goals planned on {name['map']} (map_to_odom {map_to_odom})" if planning is not None
                  else "goals driven to straight (~plan_on_map false)")
    rospy.loginfo("expertnav: policy %s (%s), %.1f Hz, stale after %.2f s", pol.path, pol.backend, rate, stale_s)
    if provenance_line(pol):
        rospy.loginfo("expertnav: policy %s", provenance_line(pol))

    loop = NodeLoop(ctrl, rate)

    def tick() -> None:
        t = loop.tick()
        if t.send_cmd:
            cmd = Twist()
            cmd.linear.x, cmd.angular.z = t.out.v, t.out.w
            pub_cmd.publish(cmd)
        pub_reached.publish(Bool(data=t.out.goal_reached))
        if t.status is not None:
            pub_status.publish(String(data=t.status))
            rospy.loginfo("expertnav: %s %s", t.out.status, t.out.detail)

    r = rospy.Rate(rate, reset=True)  # sim time jumping back (a Gazebo reset) must not end the node
    try:
        while not rospy.is_shutdown():
            tick()
            try:
                r.sleep()
            except rospy.ROSInterruptException:
                break
    finally:
        try:  # the loop's other exits (an exception); at shutdown stop_robot has sent it already
            pub_cmd.publish(Twist())
        except Exception:  # the publisher may already be closed at shutdown
            pass
