"""The simulator as a robot on ROS 1 and ROS 2, hand-built policies, and the reference episode.

Shared by tests/deploy/ros (ROS 1) and tests/deploy/ros2 (ROS 2); tests/deploy/conftest.py puts
this folder on sys.path. Run as a script it plays the robot in a test's ROS graph::

    python tests/deploy/simrobot.py --ros 2 --out result.json [--stamped] [--lidar-yaw PI] [--route path|map]

**The robot.** A ``BatchSim`` with ``num_envs=1`` publishes its scan as a sensor_msgs/LaserScan
(180 beams of 1 deg from -pi/2, no return as +inf; with ``--lidar-yaw Y`` as a lidar mounted at
heading Y, so the node needs ``scan_yaw_offset = Y``) and its pose as nav_msgs/Odometry, sends the
goal on the goal topic, and advances the simulator one step (dt = 0.1 s) for each /cmd_vel
message, then publishes the new state at once: the node's 10 Hz timer paces the episode, and each
tick sees the state that the previous command produced, as the simulator driven directly does. The
episode starts at the first command other than zero (the zeros a node sends while it has no goal
move nothing) and ends when the simulator says goal, collision or truncation. While no command
comes (before the goal, after it) the state is republished every 0.1 s, so the node's inputs stay
fresh. The result (JSON): outcome, steps, poses after each step, the commands applied, what the
node said on goal_reached and status, and the commands after the end.

**Routes** (``--route``, in expert_hall from :data:`HALL_START` through a doorway to
:data:`HALL_GOAL`): ``path`` sends the routes' plan (:func:`hall_plan`) as a nav_msgs/Path in
``odom`` on the path topic instead of a goal; ``map`` publishes the world's occupancy grid on /map
(latched, frame ``map``) and sends the goal in ``map``, for a node that plans itself. The
reference is then :func:`controller_episode`: the same controller driving the simulator directly.

**Timing.** A state that reaches the node after its next tick (> 100 ms of message latency, a
loaded machine) makes that tick decide on the previous state, and that step differs from the
reference; :func:`other_state_decisions` counts such steps, :func:`compare` holds the tolerance.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:  # run as a script from anywhere
    sys.path.insert(0, str(REPO))

START = (1.5, 5.0, 0.0)
GOAL = (5.5, 5.0)  # 4 m ahead, past a pillar just right of the straight line
PILLAR = {"type": "circle", "name": "pillar", "center": [3.6, 4.5], "radius": 0.3}
MAX_STEPS = 150  # 15 s of simulated time; the reference episode takes 6
HALL_START = (2.0, 2.0, 0.0)  # in expert_hall's corridor
HALL_GOAL = (4.7, 6.5)  # in the hall, through the doorway at x 4.0-5.4 of the corridor wall (y = 4)


# ----------------------------------------------------------------------------- worlds
def empty_world():
    from expertnav.core.worlds import parse_world

    return parse_world({"name": "empty", "size": [20.0, 10.0]}, source="test:empty")


def pillar_world():
    """12 m x 10 m, walls around, one pillar beside the straight line from START to GOAL."""
    from expertnav.core.worlds import parse_world

    return parse_world({"name": "pillar", "size": [12.0, 10.0], "boundary": {"thickness": 0.2},
                        "obstacles": [PILLAR]}, source="test:pillar")


def hall_world():
    from expertnav.core.worlds import load_world

    return load_world("expert_hall")


def hall_grid():
    from expertnav.core.worlds import rasterize

    return rasterize(hall_world())


def hall_plan():
    """The routes' plan (the robot nodes' planner) from HALL_START to HALL_GOAL: (K, 2)."""
    from expertnav.core.planning import GlobalPlanner
    from expertnav.deploy.ros.mapplan import ROBOT_PLANNER

    return GlobalPlanner(hall_grid(), **ROBOT_PLANNER).plan(HALL_START, HALL_GOAL)


# ----------------------------------------------------------------------------- policies
def go_to_goal_actor(turn_gain: float = 2.0, v_max: float = 0.6, v_slope: float = 1.5, avoid: float = 0.0,
                     reach: float = 1.5, slow: float = 0.0):
    """An Actor whose weights make it a go-to-goal controller; every other weight is zero.

    v = (tanh(atanh(2 v_max - 1) - v_slope |theta| - slow (p_r + p_l)) + 1) / 2 and
    w = tanh(turn_gain theta + avoid (p_r - p_l)), where theta/pi (the actor's own input scaling)
    passes as relu(s), relu(-s) through every layer, and p_r, p_l are the summed proximities
    relu(reach / 10 - bag / 10) of the five lidar bags front right (-45..0 deg) and front left
    (0..45 deg): with ``avoid`` > 0 it turns away from what it sees ahead, so the lidar steers it
    and a scan read wrongly (mirrored, turned) changes its path. ``avoid = 0``: the ROS 1 test's
    lidar-blind controller."""
    import torch

    from expertnav.core.agents.networks import Actor

    actor = Actor(scale_inputs=True)
    with torch.no_grad():
        for p in actor.parameters():
            p.zero_()
        enc, dec = actor.encoder, actor.decoder
        enc.internal[0].weight[0, 1], enc.internal[0].weight[1, 1] = 1.0, -1.0  # internal input 1 = theta
        for lin in (enc.internal[2], dec[0], dec[2]):
            lin.weight[0, 0] = lin.weight[1, 1] = 1.0
        enc.state[0].weight[0, 10] = enc.state[0].weight[1, 11] = 1.0  # after the 10 lidar features
        enc.state[2].weight[0, 0] = enc.state[2].weight[1, 1] = 1.0
        dec[4].weight[0, 0] = dec[4].weight[0, 1] = -v_slope * math.pi
        dec[4].bias[0] = math.atanh(2.0 * v_max - 1.0)
        dec[4].weight[1, 0], dec[4].weight[1, 1] = turn_gain * math.pi, -turn_gain * math.pi
        if avoid or slow:
            for j, bag in enumerate(range(5, 15)):  # hidden unit j: relu(reach/10 - bag/10)
                enc.external[0].weight[j, bag] = -1.0
                enc.external[0].bias[j] = reach / 10.0
                enc.external[2].weight[0 if bag < 10 else 1, j] = 1.0  # p_r, p_l
            enc.state[0].weight[2, 0] = enc.state[0].weight[3, 1] = 1.0
            for lin in (enc.state[2], dec[0], dec[2]):
                lin.weight[2, 2] = lin.weight[3, 3] = 1.0
            dec[4].weight[1, 2], dec[4].weight[1, 3] = avoid, -avoid
            dec[4].weight[0, 2] = dec[4].weight[0, 3] = -slow
    return actor.eval()


def avoiding_actor():
    """The go-to-goal controller that turns away from obstacles ahead (the closed-loop tests' policy)."""
    return go_to_goal_actor(v_max=0.8, avoid=20.0, reach=2.0)


def save_policy(actor, folder: Path, onnx: bool = True) -> Path:
    """``actor`` as a run folder (checkpoints/latest.pt) and, with ``onnx``, its ONNX export: the path."""
    from expertnav.core.checkpoint import save_policy_checkpoint
    from expertnav.method.config import Config

    save_policy_checkpoint(folder / "checkpoints" / "latest.pt", actor, Config(), None)
    if not onnx:
        return folder
    from expertnav.deploy.export import export_onnx

    return Path(export_onnx(folder, folder / "policy.onnx"))


# ----------------------------------------------------------------------------- messages
def scan_message_fields(scan180: np.ndarray, lidar_yaw: float = 0.0) -> dict:
    """BatchSim's 180 beams as LaserScan fields, no return as +inf; ``lidar_yaw``: the heading (rad)
    of the lidar in the robot frame, so its angles are the robot's minus that (wrapped to [-pi, pi))."""
    inc = math.pi / 180.0
    ranges = np.where(scan180 >= 10.0, np.inf, scan180).astype(np.float32)
    a0 = (-math.pi / 2 - lidar_yaw + math.pi) % (2 * math.pi) - math.pi
    return dict(ranges=ranges, angle_min=a0, angle_increment=inc, angle_max=a0 + 179 * inc,
                range_min=0.0, range_max=10.0)


# ----------------------------------------------------------------------------- the reference
def reference_episode(policy, world=None, start=START, goal=GOAL, max_steps: int = MAX_STEPS) -> dict:
    """The policy driving the simulator directly: ``policy.command(sim.obs)`` each step (the
    simulator's own observation, no messages). Same keys as the robot's result."""
    from expertnav.core.config import SimConfig
    from expertnav.core.constants import V_MAX, V_MIN, W_MAX, W_MIN
    from expertnav.core.sim import BatchSim

    sim = BatchSim(world or pillar_world(), 1, SimConfig(lidar_noise=0.0))
    sim.reset(start=[start], goal=[goal])

    def decide():
        v, w = (float(x) for x in policy.command(sim.obs[0]))
        return min(max(v, V_MIN), V_MAX), min(max(w, W_MIN), W_MAX), False

    return _sim_episode(sim, decide, max_steps)


def _sim_episode(sim, decide, max_steps: int, tick=lambda: None) -> dict:
    """Drive env 0 of ``sim`` with ``decide() -> (v, w, goal_reached)`` until its episode ends, then
    ``tick()`` after each step: the robot's result keys."""
    poses, cmds, outcome = [], [], "timeout"
    for _ in range(max_steps):
        v, w, reached = decide()
        res = sim.step(np.array([[v, w]]))
        tick()
        poses.append(res.pose[0].tolist())
        cmds.append([v, w])
        if res.goal[0] or res.collision[0] or res.truncated[0] or reached:
            outcome = "goal" if res.goal[0] or reached else "collision" if res.collision[0] else "timeout"
            break
    return {"outcome": outcome, "steps": len(poses), "poses": poses, "cmds": cmds}


def controller_episode(policy, route: str, max_steps: int = MAX_STEPS) -> dict:
    """The nodes' controller (``route`` 'path': following :func:`hall_plan`; 'map': planning on the
    hall's grid) driving the simulator directly, one tick per step, as the lockstep robot does: the
    reference of a route episode. Same keys as the robot's result."""
    from expertnav.core.config import SimConfig
    from expertnav.core.sim import BatchSim
    from expertnav.deploy.ros.controller import Controller
    from expertnav.deploy.ros.mapplan import MapPlanning

    clock = [0.0]
    mp = None
    if route == "map":
        mp = MapPlanning()
        mp.set_map(hall_grid(), "map")
    ctrl = Controller(policy, clock=lambda: clock[0], map_planning=mp)
    if route == "path":
        ctrl.set_path(hall_plan(), "odom")
    else:
        ctrl.set_goal(*HALL_GOAL, frame="map")
    sim = BatchSim(hall_world(), 1, SimConfig(lidar_noise=0.0))
    sim.reset(start=[HALL_START], goal=[HALL_GOAL])

    def decide():
        ctrl.update_scan(**scan_message_fields(sim.scan[0]))
        ctrl.update_odom(*(float(x) for x in sim.pose[0]), frame="odom")
        out = ctrl.step()
        return out.v, out.w, out.goal_reached

    def tick():
        clock[0] += 0.1

    return _sim_episode(sim, decide, max_steps, tick)


def path_deviation(poses: list, ref_poses: list, start=START) -> float:
    """The largest distance (m) from a point of ``poses`` to the reference path (the polyline
    through ``start`` and ``ref_poses``)."""
    ref = np.array([start[:2]] + [p[:2] for p in ref_poses])
    a, b = ref[:-1], ref[1:]
    ab = b - a
    L2 = np.maximum((ab * ab).sum(1), 1e-18)
    worst = 0.0
    for p in np.array([q[:2] for q in poses]):
        t = np.clip(((p - a) * ab).sum(1) / L2, 0.0, 1.0)
        worst = max(worst, float(np.min(np.hypot(*(a + t[:, None] * ab - p).T))))
    return worst


def other_state_decisions(policy, res: dict, world=None, start=START, goal=GOAL, tol: float = 1e-4) -> int:
    """How many of a ROS episode's commands are not the policy's command for the state they were
    applied to (replaying them in a fresh simulator): the node decided on an older state (a late
    message) or on a differently read one (a scan conversion error makes it every step)."""
    from expertnav.core.config import SimConfig
    from expertnav.core.constants import V_MAX, V_MIN, W_MAX, W_MIN
    from expertnav.core.sim import BatchSim

    sim = BatchSim(world or pillar_world(), 1, SimConfig(lidar_noise=0.0))
    sim.reset(start=[start], goal=[goal])
    n = 0
    for v, w in res["cmds"]:
        ev, ew = (float(x) for x in policy.command(sim.obs[0]))
        ev, ew = min(max(ev, V_MIN), V_MAX), min(max(ew, W_MIN), W_MAX)
        n += abs(ev - v) > tol or abs(ew - w) > tol
        sim.step(np.array([[v, w]]))
    return n


#: The tolerance of a ROS episode against the reference (see :func:`compare`).
PATH_TOL_M = 0.10
STEPS_TOL = 2


def compare(res: dict, ref: dict, decisions_on_other_states: int = 0, start=START, goal=GOAL) -> list[str]:
    """What differs beyond the tolerance between a ROS episode ``res`` and the reference ``ref``
    (empty: the same episode): the outcome must be the same, the goal reached in ``ref['steps']
    +- STEPS_TOL`` steps with every pose within ``PATH_TOL_M`` of the reference path, and at most
    half of the commands decided on another state than the one they were applied to
    (``decisions_on_other_states``, :func:`other_state_decisions`: a scan read wrongly makes it
    every command).

    Why not exact: in lockstep the poses are the reference's (up to float32 scan ranges and the
    quaternion round trip, ~1e-7 in a command), but a state that reaches the node after its next
    100 ms tick (message passing on a loaded machine) makes that tick decide on the previous state.
    Simulated with this policy and world: with 3%, 10% or 30% of the decisions taken on the
    previous state (30 random episodes each), or every decision one step late, the path stayed
    within 0.045 m of the reference and the goal came within +-1 step. The tolerance is about twice
    that: 0.10 m (one step at the policy's 0.8 m/s is 0.08 m) and 2 steps."""
    bad = []
    if res["outcome"] != ref["outcome"]:
        bad.append(f"outcome {res['outcome']} (reference {ref['outcome']})")
    if abs(res["steps"] - ref["steps"]) > STEPS_TOL:
        bad.append(f"{res['steps']} steps (reference {ref['steps']} +- {STEPS_TOL})")
    dev = path_deviation(res["poses"], ref["poses"], start) if res["poses"] else math.inf
    if dev > PATH_TOL_M:
        bad.append(f"path {dev:.3f} m from the reference path (tolerance {PATH_TOL_M} m)")
    if decisions_on_other_states > max(1, res["steps"]) / 2:
        bad.append(f"{decisions_on_other_states} of {res['steps']} commands are not the policy's for the state "
                   "they were applied to")
    if res["poses"] and ref["outcome"] == "goal":
        end = res["poses"][-1]
        if math.hypot(end[0] - goal[0], end[1] - goal[1]) >= 0.3:
            bad.append(f"ends at {end[:2]}, not within 0.3 m of the goal {goal}")
    return bad


# ----------------------------------------------------------------------------- the robot
class Episode:
    """The simulator side of the lockstep loop, independent of the ROS version."""

    def __init__(self, world, start, goal, lidar_yaw: float, max_steps: int) -> None:
        from expertnav.core.config import SimConfig
        from expertnav.core.sim import BatchSim

        self.sim = BatchSim(world, 1, SimConfig(lidar_noise=0.0))
        self.sim.reset(start=[start], goal=[goal])
        self.lidar_yaw, self.max_steps = lidar_yaw, max_steps
        self.started = False
        self.outcome = None
        self.poses, self.cmds, self.after = [], [], []
        self.last_cmd_t = self.end_t = -math.inf

    def state(self) -> tuple[dict, tuple[float, float, float]]:
        return scan_message_fields(self.sim.scan[0], self.lidar_yaw), tuple(float(x) for x in self.sim.pose[0])

    def command(self, v: float, w: float) -> bool:
        """Apply one command; True when the state changed (publish it)."""
        self.last_cmd_t = time.monotonic()
        if self.outcome is not None:
            self.after.append([v, w])
            return False
        if not self.started:
            if v == 0.0 and w == 0.0:
                return False
            self.started = True
        res = self.sim.step(np.array([[v, w]]))
        self.poses.append(res.pose[0].tolist())
        self.cmds.append([v, w])
        if res.goal[0] or res.collision[0] or res.truncated[0] or len(self.poses) >= self.max_steps:
            self.outcome = "goal" if res.goal[0] else "collision" if res.collision[0] else "timeout"
            self.end_t = time.monotonic()
        return True

    def result(self, **extra) -> dict:
        return {"outcome": self.outcome or "timeout", "steps": len(self.poses), "poses": self.poses,
                "cmds": self.cmds, "after": self.after, **extra}


def _common_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ros", choices=["1", "2"], required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--world", choices=["pillar", "empty"], default="pillar")
    ap.add_argument("--route", choices=["path", "map"], default=None,
                    help="in expert_hall: send the plan as a nav_msgs/Path, or publish /map and a goal in 'map'")
    ap.add_argument("--path-topic", default="/plan")
    ap.add_argument("--lidar-yaw", type=float, default=0.0)
    ap.add_argument("--stamped", action="store_true", help="ROS 2: cmd_vel is TwistStamped")
    ap.add_argument("--goal-topic", default=None)
    ap.add_argument("--quiet", type=float, default=1.5,
                    help="after the episode, record commands until none came for this long, s")
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--max-steps", type=int, default=MAX_STEPS)
    return ap.parse_args(argv)


def _episode(a) -> Episode:
    if a.route:
        return Episode(hall_world(), HALL_START, HALL_GOAL, a.lidar_yaw, a.max_steps)
    return Episode(pillar_world() if a.world == "pillar" else empty_world(), START, GOAL, a.lidar_yaw, a.max_steps)


def _path_message(path_type, pose_type, points, frame: str):
    """A nav_msgs/Path (either ROS's) through ``points`` (K, 2) in ``frame``."""
    msg = path_type()
    msg.header.frame_id = frame
    for x, y in points:
        p = pose_type()
        p.header.frame_id = frame
        p.pose.position.x, p.pose.position.y, p.pose.orientation.w = float(x), float(y), 1.0
        msg.poses.append(p)
    return msg


def _fill_grid(msg, grid, frame: str) -> None:
    """An OccupancyGrid message (either ROS's) from an expertnav grid (no rotation)."""
    msg.header.frame_id = frame
    h, w = grid.shape
    msg.info.resolution, msg.info.width, msg.info.height = grid.resolution, w, h
    msg.info.origin.position.x, msg.info.origin.position.y = grid.origin[0], grid.origin[1]
    msg.info.origin.orientation.w = 1.0
    msg.data = grid.data.ravel().tolist()


def _loop(ep: Episode, publish, spin, state_flags: dict, timeout: float, quiet: float) -> None:
    """The robot's main loop: ``spin(dt)`` delivers callbacks (which call ``ep.command`` and set
    ``state_flags['fresh']`` when a new state must go out); republish every 0.1 s otherwise. Ends
    ``quiet`` s after the last command once the episode is over (the node's zeros, then silence)."""
    end = time.monotonic() + timeout
    last_pub = 0.0
    while time.monotonic() < end:
        spin(0.01)
        now = time.monotonic()
        if state_flags.pop("fresh", False) or now - last_pub > 0.1:
            publish()
            last_pub = now
        if ep.outcome is not None and now - max(ep.last_cmd_t, ep.end_t) > quiet:
            break


def robot_ros2(a) -> dict:
    import rclpy
    from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import LaserScan
    from std_msgs.msg import Bool, String

    ctx = Context()
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("sim_robot", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ep = _episode(a)
    flags, said = {}, {"reached": [], "statuses": [], "reached_at_end": False}
    latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub_scan = node.create_publisher(LaserScan, "/scan", qos_profile_sensor_data)
    pub_odom = node.create_publisher(Odometry, "/odom", 10)  # reliable, as diff_drive_controller's
    pub_goal = node.create_publisher(PoseStamped, a.goal_topic or "/goal_pose", 1)
    pub_path = pub_map = None
    if a.route == "path":
        from nav_msgs.msg import Path as PathMsg

        pub_path = node.create_publisher(PathMsg, a.path_topic, 1)
        path_msg = _path_message(PathMsg, PoseStamped, hall_plan(), "odom")
    elif a.route == "map":
        from nav_msgs.msg import OccupancyGrid

        map_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)  # as map_server's
        pub_map = node.create_publisher(OccupancyGrid, "/map", map_qos)
        grid_msg = OccupancyGrid()
        _fill_grid(grid_msg, hall_grid(), "map")
        pub_map.publish(grid_msg)

    def on_cmd(m):
        t = m.twist if a.stamped else m
        if ep.command(t.linear.x, t.angular.z):
            flags["fresh"] = True

    def on_reached(m):
        said["reached"].append(bool(m.data))
        if ep.outcome is not None and m.data:
            said["reached_at_end"] = True

    node.create_subscription(TwistStamped if a.stamped else Twist, "/cmd_vel", on_cmd, 10)
    node.create_subscription(Bool, "/expertnav/goal_reached", on_reached, latched)
    node.create_subscription(String, "/expertnav/status", lambda m: said["statuses"].append(m.data), latched)

    g = PoseStamped()
    g.header.frame_id = "map" if a.route == "map" else "odom"
    g.pose.position.x, g.pose.position.y = HALL_GOAL if a.route else GOAL
    g.pose.orientation.w = 1.0

    def publish():
        f, (x, y, yaw) = ep.state()
        now = node.get_clock().now().to_msg()
        s = LaserScan()
        s.header.stamp, s.header.frame_id = now, "laser"
        s.angle_min, s.angle_max, s.angle_increment = f["angle_min"], f["angle_max"], f["angle_increment"]
        s.scan_time, s.range_min, s.range_max = 0.1, f["range_min"], f["range_max"]
        s.ranges = f["ranges"].tolist()
        pub_scan.publish(s)
        o = Odometry()
        o.header.stamp, o.header.frame_id, o.child_frame_id = now, "odom", "base_link"
        o.pose.pose.position.x, o.pose.pose.position.y = x, y
        o.pose.pose.orientation.z, o.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        pub_odom.publish(o)
        if not ep.started:  # until the node drives: a goal sent before it matched us would be lost
            if pub_path is not None:
                path_msg.header.stamp = now
                pub_path.publish(path_msg)
            else:
                g.header.stamp = now
                pub_goal.publish(g)

    end = time.monotonic() + a.timeout
    while time.monotonic() < end and not (pub_scan.get_subscription_count() and pub_odom.get_subscription_count()
                                          and (pub_path or pub_goal).get_subscription_count()
                                          and (pub_map is None or pub_map.get_subscription_count())
                                          and node.count_publishers("/cmd_vel")):
        ex.spin_once(timeout_sec=0.05)
    _loop(ep, publish, lambda dt: ex.spin_once(timeout_sec=dt), flags, max(1.0, end - time.monotonic()), a.quiet)
    out = ep.result(**said)
    ex.shutdown()
    node.destroy_node()
    ctx.try_shutdown()
    return out


def robot_ros1(a) -> dict:
    import queue

    from expertnav.deploy.ros import import_rospy

    rospy = import_rospy()
    from geometry_msgs.msg import PoseStamped, Twist
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import LaserScan
    from std_msgs.msg import Bool, String

    rospy.init_node("sim_robot", disable_signals=True)
    ep = _episode(a)
    flags, said = {}, {"reached": [], "statuses": [], "reached_at_end": False}
    inbox: "queue.Queue" = queue.Queue()  # rospy's callbacks run on their own threads: step the sim here
    pub_scan = rospy.Publisher("/scan", LaserScan, queue_size=1)
    pub_odom = rospy.Publisher("/odom", Odometry, queue_size=1)
    pub_goal = rospy.Publisher(a.goal_topic or "/move_base_simple/goal", PoseStamped, queue_size=1, latch=True)
    pub_path = pub_map = None
    if a.route == "path":
        from nav_msgs.msg import Path as PathMsg

        pub_path = rospy.Publisher(a.path_topic, PathMsg, queue_size=1, latch=True)
        path_msg = _path_message(PathMsg, PoseStamped, hall_plan(), "odom")
    elif a.route == "map":
        from nav_msgs.msg import OccupancyGrid

        pub_map = rospy.Publisher("/map", OccupancyGrid, queue_size=1, latch=True)  # as map_server's
        grid_msg = OccupancyGrid()
        _fill_grid(grid_msg, hall_grid(), "map")
        pub_map.publish(grid_msg)
    sub_cmd = rospy.Subscriber("/cmd_vel", Twist, lambda m: inbox.put(("cmd", m)), queue_size=10)
    rospy.Subscriber("/expertnav/goal_reached", Bool, lambda m: inbox.put(("reached", m)), queue_size=10)
    rospy.Subscriber("/expertnav/status", String, lambda m: inbox.put(("status", m)), queue_size=10)

    def spin(dt):
        try:
            kind, m = inbox.get(timeout=dt)
        except queue.Empty:
            return
        if kind == "cmd":
            if ep.command(m.linear.x, m.angular.z):
                flags["fresh"] = True
        elif kind == "reached":
            said["reached"].append(bool(m.data))
            said["reached_at_end"] |= ep.outcome is not None and bool(m.data)
        else:
            said["statuses"].append(m.data)

    g = PoseStamped()
    g.header.frame_id = "map" if a.route == "map" else "odom"
    g.pose.position.x, g.pose.position.y = HALL_GOAL if a.route else GOAL
    g.pose.orientation.w = 1.0

    def publish():
        f, (x, y, yaw) = ep.state()
        now = rospy.Time.now()
        s = LaserScan()
        s.header.stamp, s.header.frame_id = now, "laser"
        s.angle_min, s.angle_max, s.angle_increment = f["angle_min"], f["angle_max"], f["angle_increment"]
        s.scan_time, s.range_min, s.range_max = 0.1, f["range_min"], f["range_max"]
        s.ranges = f["ranges"].tolist()
        pub_scan.publish(s)
        o = Odometry()
        o.header.stamp, o.header.frame_id, o.child_frame_id = now, "odom", "base_link"
        o.pose.pose.position.x, o.pose.pose.position.y = x, y
        o.pose.pose.orientation.z, o.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        pub_odom.publish(o)
        if not ep.started:
            if pub_path is not None:
                path_msg.header.stamp = now
                pub_path.publish(path_msg)
            else:
                g.header.stamp = now
                pub_goal.publish(g)

    end = time.monotonic() + a.timeout
    while time.monotonic() < end and not (pub_scan.get_num_connections() and pub_odom.get_num_connections()
                                          and (pub_path or pub_goal).get_num_connections()
                                          and (pub_map is None or pub_map.get_num_connections())
                                          and sub_cmd.get_num_connections()):
        time.sleep(0.05)
    _loop(ep, publish, spin, flags, max(1.0, end - time.monotonic()), a.quiet)
    out = ep.result(**said)
    rospy.signal_shutdown("done")
    return out


def main(argv=None) -> int:
    a = _common_args(argv)
    res = robot_ros2(a) if a.ros == "2" else robot_ros1(a)
    Path(a.out).write_text(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
