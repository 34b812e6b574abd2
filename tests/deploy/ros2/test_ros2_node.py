"""The ROS 2 node (``expertnav ros2 run``) in real ROS 2 graphs (rclpy, Fast DDS, one domain per session).

- closed loops: ``tests/deploy/simrobot.py --ros 2`` plays the robot with the simulator and the
  node, a separate process, drives it past a pillar to a goal given on /goal_pose; the episode must
  end as the same policy's episode in the simulator driven directly (simrobot.compare: the same
  outcome, the path within 0.10 m and the goal within 2 steps);
- a plain rclpy client: moving /cmd_vel commands, then a zero once its inputs stop, then silence;
  the parameters and QoS as ``ros2 param list`` and ``ros2 topic info -v`` would show them;
- SIGINT / SIGTERM while driving: the last command the robot gets is a zero.

Without the ROS 2 wheels (the ros2 extra; Linux x86_64, CPython 3.10-3.13) these tests skip,
except the ones checking that ``expertnav ros2 run`` then fails in one line naming the extra.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import simrobot as sr

REPO = Path(__file__).resolve().parents[3]
TIMEOUT = 60


@pytest.fixture(scope="module")
def policies(tmp_path_factory):
    """The closed-loop policy (simrobot.avoiding_actor) as a run folder and as ONNX."""
    pytest.importorskip("onnxruntime")
    d = tmp_path_factory.mktemp("avoid")
    onnx = sr.save_policy(sr.avoiding_actor(), d)
    return {"onnx": onnx, "run": d}


def _node(env, policy, log: Path, *args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "expertnav.cli", "ros2", "run", "--policy", str(policy), *args],
                            env=env, cwd=REPO, stdout=open(log, "w"), stderr=subprocess.STDOUT)


def _stop(proc: subprocess.Popen, sig=signal.SIGINT, timeout: float = 15) -> int:
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
    return proc.returncode


def _logs(*paths: Path) -> str:
    return "\n".join(f"--- {p.name}\n{p.read_text()[-3000:]}" for p in paths if p.exists())


# ----------------------------------------------------------------------------- closed loops
CASES = {
    # the defaults: an ONNX policy, Twist, a lidar facing forward
    "onnx-twist": dict(policy="onnx", robot=[], node=[]),
    # a run folder (TorchPolicy); Nav2-style TwistStamped and a lidar mounted facing backwards, both
    # set as ROS 2 parameters
    "run-stamped-backwards-lidar": dict(
        policy="run", robot=["--stamped", "--lidar-yaw", repr(math.pi)],
        node=["--ros-args", "-p", "cmd_vel_stamped:=true", "-p", f"scan_yaw_offset:={math.pi!r}"]),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_closed_loop_matches_the_simulator(ros2_env, policies, case, tmp_path):
    c = CASES[case]
    from expertnav.deploy.policies import load_policy

    ref = sr.reference_episode(load_policy(policies["onnx"]))
    assert ref["outcome"] == "goal" and 40 < ref["steps"] < 80, ref["steps"]  # the pillar is passed, not hit
    node_log, robot_log, out = tmp_path / "node.log", tmp_path / "robot.log", tmp_path / "robot.json"
    node = _node(ros2_env, policies[c["policy"]], node_log, *c["node"])
    try:
        robot = subprocess.run([sys.executable, str(REPO / "tests/deploy/simrobot.py"), "--ros", "2", "--out", str(out),
                                "--timeout", "45", *c["robot"]], env=ros2_env, cwd=REPO, stdout=open(robot_log, "w"),
                               stderr=subprocess.STDOUT, timeout=TIMEOUT)
        assert robot.returncode == 0 and out.is_file(), _logs(robot_log, node_log)
        assert node.poll() is None, _logs(node_log)
    finally:
        rc = _stop(node)
    res = json.loads(out.read_text())
    other = sr.other_state_decisions(load_policy(policies["onnx"]), res)
    bad = sr.compare(res, ref, other)
    assert not bad, (bad, f"{other} commands decided on another state", _logs(node_log))
    assert res["reached_at_end"] and any(s.startswith("goal reached") for s in res["statuses"]), res["statuses"]
    # after the goal: zeros for 1 s (10 ticks; one may have been in flight), then silence
    assert res["after"] and all(v == w == 0.0 for v, w in res["after"]) and 8 <= len(res["after"]) <= 12, res["after"]
    assert rc == 0, _logs(node_log)


ROUTES = {
    # Nav2's planner's topic: a nav_msgs/Path in odom, followed to its end
    "path-on-plan": dict(robot=["--route", "path"], node=[]),
    # the node plans itself on /map (latched, as map_server's) for a goal given in the map frame
    "plan-on-map": dict(robot=["--route", "map"], node=["--plan-on-map"]),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(ROUTES))
def test_route_closed_loop_drives_the_path_to_its_end(ros2_env, policies, case, tmp_path):
    """expert_hall, from the corridor through a doorway into the hall: the node follows the plan
    (given, or its own on /map) as the same controller driving the simulator directly does
    (simrobot.controller_episode): the same outcome, the path within 0.10 m, the end within 2 steps."""
    c = ROUTES[case]
    from expertnav.deploy.policies import load_policy

    route = c["robot"][1]
    ref = sr.controller_episode(load_policy(policies["onnx"]), route)
    assert ref["outcome"] == "goal", ref["outcome"]
    node_log, robot_log, out = tmp_path / "node.log", tmp_path / "robot.log", tmp_path / "robot.json"
    node = _node(ros2_env, policies["onnx"], node_log, *c["node"])
    try:
        robot = subprocess.run([sys.executable, str(REPO / "tests/deploy/simrobot.py"), "--ros", "2", "--out", str(out),
                                "--timeout", "45", *c["robot"]], env=ros2_env, cwd=REPO, stdout=open(robot_log, "w"),
                               stderr=subprocess.STDOUT, timeout=TIMEOUT)
        assert robot.returncode == 0 and out.is_file(), _logs(robot_log, node_log)
        assert node.poll() is None, _logs(node_log)
    finally:
        rc = _stop(node)
    res = json.loads(out.read_text())
    bad = sr.compare(res, ref, 0, start=sr.HALL_START, goal=sr.HALL_GOAL)
    assert not bad, (bad, _logs(node_log))
    assert max(p[1] for p in res["poses"]) > 5.0  # through the doorway, into the hall
    assert res["reached_at_end"] and any(s.startswith("goal reached") for s in res["statuses"]), res["statuses"]
    assert any("m left, waypoint" in s for s in res["statuses"]), res["statuses"]
    assert res["after"] and all(v == w == 0.0 for v, w in res["after"]) and 8 <= len(res["after"]) <= 12, res["after"]
    assert rc == 0, _logs(node_log)


# ----------------------------------------------------------------------------- an rclpy client
class Client:
    """A plain rclpy node in this process: publishes scan, odometry and a goal, records /cmd_vel."""

    def __init__(self, stamped: bool = False) -> None:
        import rclpy
        from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
        from nav_msgs.msg import Odometry
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import LaserScan
        from std_msgs.msg import String

        self.ctx = Context()
        rclpy.init(context=self.ctx, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("client", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.cmds: list[tuple[float, float, float]] = []  # (t, v, w)
        self.goal = None
        self.statuses: list[str] = []
        self.LaserScan, self.Odometry, self.PoseStamped = LaserScan, Odometry, PoseStamped
        self.pub_scan = self.node.create_publisher(LaserScan, "/scan", 10)  # reliable: matches best effort
        self.pub_odom = self.node.create_publisher(Odometry, "/odom", 10)
        self.pub_goal = self.node.create_publisher(PoseStamped, "/goal_pose", 10)

        def on_cmd(m):
            t = m.twist if stamped else m
            self.cmds.append((time.monotonic(), t.linear.x, t.angular.z))

        self.node.create_subscription(TwistStamped if stamped else Twist, "/cmd_vel", on_cmd, 10)
        latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(String, "/expertnav/status", lambda m: self.statuses.append(m.data), latched)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.01)

    def wait_for(self, cond, timeout: float, feed: bool = False) -> bool:
        end = time.monotonic() + timeout
        last = 0.0
        while time.monotonic() < end:
            if cond():
                return True
            if feed and time.monotonic() - last >= 0.1:
                self.feed()
                last = time.monotonic()
            self.ex.spin_once(timeout_sec=0.01)
        return cond()

    def feed(self) -> None:
        """A still robot at the origin of 'odom', free space (5 m) in front."""
        f = sr.scan_message_fields(np.full(180, 5.0, dtype=np.float32))
        s = self.LaserScan()
        s.header.frame_id = "laser"
        s.angle_min, s.angle_max, s.angle_increment = f["angle_min"], f["angle_max"], f["angle_increment"]
        s.range_min, s.range_max, s.ranges = f["range_min"], f["range_max"], f["ranges"].tolist()
        self.pub_scan.publish(s)
        o = self.Odometry()
        o.header.frame_id, o.pose.pose.orientation.w = "odom", 1.0
        self.pub_odom.publish(o)
        if self.goal is not None and not any(v > 0 for _, v, _ in self.cmds):  # a goal sent before the
            self.pub_goal.publish(self.goal)  # node matched this publisher is lost: again until it drives

    def send_goal(self, x: float, y: float, frame: str = "odom") -> None:
        g = self.PoseStamped()
        g.header.frame_id = frame
        g.pose.position.x, g.pose.position.y, g.pose.orientation.w = x, y, 1.0
        assert self.wait_for(lambda: self.pub_goal.get_subscription_count() > 0, 20), "the node never subscribed"
        self.goal = g
        self.pub_goal.publish(g)

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()
        self.ctx.try_shutdown()


@pytest.fixture
def client(ros2_env):
    c = Client()
    yield c
    c.close()


def test_client_gets_moving_commands_then_a_zero_when_its_inputs_stop(ros2_env, policies, client, tmp_path):
    log = tmp_path / "node.log"
    node = _node(ros2_env, policies["onnx"], log)
    try:
        client.send_goal(3.0, 0.0)
        assert client.wait_for(lambda: any(v > 0.3 for _, v, _ in client.cmds), 30, feed=True), _logs(log)
        client.wait_for(lambda: False, 0.5, feed=True)  # half a second of driving
        moving = [c for c in client.cmds if c[1] > 0.3]
        t_stop = time.monotonic()  # the inputs stop here
        n = len(client.cmds)
        assert client.wait_for(lambda: any(v == w == 0.0 for _, v, w in client.cmds[n:]), 3), client.cmds[n:]
        t_zero = next(t for t, v, w in client.cmds[n:] if v == w == 0.0)
        assert 0.3 < t_zero - t_stop < 1.2, t_zero - t_stop  # stale after 0.5 s, at the next tick
        client.spin(2.0)
        after = [c for c in client.cmds if c[0] >= t_zero]
        assert all(v == w == 0.0 for _, v, w in after), after  # nothing moving after the stop
        assert 8 <= len(after) <= 12 and after[-1][0] - t_zero < 1.3, len(after)  # 1 s of zeros, then silence
        assert len(moving) >= 3 and any(s.startswith("stale: ") for s in client.statuses), client.statuses
        assert node.poll() is None, _logs(log)
    finally:
        assert _stop(node) == 0, _logs(log)


def test_parameters_and_qos_as_the_command_line_tools_show_them(ros2_env, policies, client, tmp_path):
    """What ``ros2 param list /expertnav`` / ``ros2 param get`` and ``ros2 topic info -v`` show,
    through the same services and graph queries; a parameter given on the command line wins over
    the default, a CLI option over ``-p``, and the parameters are read only."""
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterValue
    from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    log = tmp_path / "node.log"
    node = _node(ros2_env, policies["onnx"], log, "--stale", "0.8", "--over-range-free", "--ros-args", "-p", "rate:=10",
                 "-p", "stale:=0.3", "-p", "base_frame:=base_footprint", "-r", "scan:=/front/scan")
    try:
        c = client.node

        def call(srv_type, name, req):
            cli = c.create_client(srv_type, name)
            assert cli.wait_for_service(timeout_sec=20), _logs(log)
            fut = cli.call_async(req)
            assert client.wait_for(fut.done, 10)
            return fut.result()

        names = call(ListParameters, "/expertnav/list_parameters", ListParameters.Request()).result.names
        ours = ["rate", "stale", "scan_yaw_offset", "over_range_is_free", "cmd_vel_stamped", "base_frame"]
        assert set(ours) <= set(names), names
        vals = call(GetParameters, "/expertnav/get_parameters", GetParameters.Request(names=ours)).values
        got = dict(zip(ours, (v.integer_value if v.type == 2 else v.double_value if v.type == 3 else
                              v.bool_value if v.type == 1 else v.string_value for v in vals)))
        assert got == {"rate": 10, "stale": 0.8, "scan_yaw_offset": 0.0, "over_range_is_free": True,
                       "cmd_vel_stamped": False, "base_frame": "base_footprint"}, got
        req = SetParameters.Request(parameters=[ParameterMsg(name="rate", value=ParameterValue(type=3, double_value=5.0))])
        res = call(SetParameters, "/expertnav/set_parameters", req).results[0]
        assert not res.successful and "read-only" in res.reason.lower().replace("read only", "read-only"), res

        assert client.wait_for(lambda: c.get_subscriptions_info_by_topic("/front/scan"), 10)  # the remap
        (scan,) = c.get_subscriptions_info_by_topic("/front/scan")
        assert scan.node_name == "expertnav" and scan.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
        (odom,) = c.get_subscriptions_info_by_topic("/odom")
        assert odom.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
        (goal,) = c.get_subscriptions_info_by_topic("/goal_pose")
        assert goal.topic_type == "geometry_msgs/msg/PoseStamped" and goal.qos_profile.reliability == \
            ReliabilityPolicy.RELIABLE and goal.qos_profile.durability == DurabilityPolicy.VOLATILE
        (cmd,) = c.get_publishers_info_by_topic("/cmd_vel")
        assert cmd.topic_type == "geometry_msgs/msg/Twist" and cmd.qos_profile.reliability == ReliabilityPolicy.RELIABLE
        (status,) = c.get_publishers_info_by_topic("/expertnav/status")
        assert status.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert client.wait_for(lambda: client.statuses, 10) and client.statuses[-1] == "idle: no goal"
    finally:
        assert _stop(node) == 0, _logs(log)


def test_a_cmd_vel_subscriber_of_the_other_type_is_named(ros2_env, policies, tmp_path):
    """Nav2 on Jazzy and ros2_control's diff drive take TwistStamped: a Twist publisher never
    connects to them, and the node says so."""
    c = Client(stamped=True)
    log = tmp_path / "node.log"
    node = _node(ros2_env, policies["onnx"], log)
    try:
        assert c.wait_for(lambda: "cmd_vel_stamped:=true" in log.read_text(), 20), _logs(log)
    finally:
        _stop(node)
        c.close()
    assert "/client subscribes to /cmd_vel as geometry_msgs/msg/TwistStamped" in log.read_text()


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_while_driving_leaves_the_robot_stopped(ros2_env, policies, client, sig, tmp_path):
    """rclpy's own SIGINT handler shuts the context down before on_shutdown callbacks, so a zero
    sent there is never published; the node's handler publishes it first."""
    log = tmp_path / "node.log"
    node = _node(ros2_env, policies["onnx"], log)
    try:
        client.send_goal(3.0, 0.0)
        assert client.wait_for(lambda: any(v > 0.3 for _, v, _ in client.cmds), 30, feed=True), _logs(log)
        client.wait_for(lambda: False, 0.3, feed=True)  # a few driving commands
        assert client.cmds[-1][1] > 0.3
        node.send_signal(sig)
        assert client.wait_for(lambda: node.poll() is not None, 15, feed=True), _logs(log)
        client.spin(0.3)
    finally:
        rc = _stop(node)
    text = log.read_text()
    assert client.cmds[-1][1:] == (0.0, 0.0), (client.cmds[-5:], _logs(log))
    assert rc == 0 and "Traceback" not in text, _logs(log)
    assert f"stopped ({sig.name}): zero command sent" in text and "not acknowledged" not in text, _logs(log)


def test_run_node_in_a_thread_stops_the_robot_when_asked(ros2_env, policies, client):
    """run_node embedded in another program: no signal handlers off the main thread; setting
    ``stop_event`` ends it with a zero command, as a signal does."""
    import threading

    from expertnav.deploy.ros2.node import run_node

    stop, errors = threading.Event(), []

    def target():
        try:
            run_node(policies["onnx"], stop_event=stop, node_name="expertnav")
        except BaseException as e:  # noqa: BLE001 - reported below
            errors.append(e)

    th = threading.Thread(target=target, daemon=True)
    th.start()
    try:
        client.send_goal(3.0, 0.0)
        assert client.wait_for(lambda: any(v > 0.3 for _, v, _ in client.cmds), 30, feed=True), errors
    finally:
        stop.set()
        th.join(timeout=15)
    assert not th.is_alive() and not errors, errors
    client.spin(0.3)
    assert client.cmds[-1][1:] == (0.0, 0.0), client.cmds[-5:]


def test_the_pretrained_policy_drives(ros2_env, policies, client, tmp_path, monkeypatch):
    """``--policy pretrained`` is the package's shipped file (here the closed-loop policy, placed
    in a temporary folder with its provenance)."""
    import shutil
    import threading

    from expertnav.deploy import policies as shipped
    from expertnav.deploy.ros2.node import run_node
    from expertnav.deploy.sidecar import add_provenance, sidecar_path

    d = tmp_path / "pretrained"
    d.mkdir()
    shutil.copy(policies["onnx"], d / "policy.onnx")
    shutil.copy(sidecar_path(policies["onnx"]), sidecar_path(d / "policy.onnx"))
    add_provenance(d / "policy.onnx", "0123abc", {"success": 1.0})
    monkeypatch.setattr(shipped, "PRETRAINED_DIR", d)
    stop, errors = threading.Event(), []

    def target():
        try:
            run_node("pretrained", stop_event=stop)
        except BaseException as e:  # noqa: BLE001 - reported below
            errors.append(e)

    th = threading.Thread(target=target, daemon=True)
    th.start()
    try:
        client.send_goal(3.0, 0.0)
        assert client.wait_for(lambda: any(v > 0.3 for _, v, _ in client.cmds), 30, feed=True), errors
    finally:
        stop.set()
        th.join(timeout=15)
    assert not th.is_alive() and not errors, errors


def test_bad_parameters_fail_in_one_line(ros2_env, policies, tmp_path):
    for args, words in ((["--ros-args", "-p", "rate:=-1.0"], "rate must be > 0 Hz, got -1.0"),
                        (["--ros-args", "-p", "cmd_vel_stamped:=3"], "cmd_vel_stamped must be true or false"),
                        (["--stale", "0"], "stale must be > 0 s"),
                        (["--ros-args", "-p", "map_to_odom:=[1.0, 2.0]"],
                         "map_to_odom must be three finite numbers"),
                        (["--lookahead", "-1"], "lookahead must be a distance >= 0 m")):
        r = subprocess.run([sys.executable, "-m", "expertnav.cli", "ros2", "run", "--policy", str(policies["onnx"]),
                            *args], env=ros2_env, cwd=REPO, capture_output=True, text=True, timeout=TIMEOUT)
        assert r.returncode == 2 and words in r.stderr, (args, r.stderr)
        last = r.stderr.strip().splitlines()[-1]
        assert last.startswith("expertnav: error: ") and words in last and "Traceback" not in r.stderr, r.stderr


# ----------------------------------------------------------------------------- without ROS 2
def _exit_code(argv) -> int:
    from expertnav.cli import main

    try:
        return main(argv)
    except SystemExit as e:
        return e.code


def test_without_rclpy_ros2_run_names_the_extra(monkeypatch, capsys, tmp_path):
    """Where the wheels are not installed (another platform or Python): one line naming the extra."""
    monkeypatch.setitem(sys.modules, "rclpy", None)  # import rclpy raises ModuleNotFoundError
    assert _exit_code(["ros2", "run", "--policy", str(tmp_path / "p.onnx")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("expertnav: error: `expertnav ros2 run` needs ROS 2: rclpy is not "
                                                   "installed: pip install 'expertnav[ros2]'"), err


def test_ros_args_are_for_ros2_run_only(capsys):
    from expertnav.cli import _split_ros_args

    assert _split_ros_args(["ros2", "run", "--policy", "p", "--ros-args", "-p", "rate:=10"]) == (
        ["ros2", "run", "--policy", "p"], ["--ros-args", "-p", "rate:=10"])
    assert _exit_code(["export", "run", "--onnx", "x.onnx", "--ros-args", "-p", "a:=1"]) == 2
    assert "--ros-args is for `expertnav ros2 run`" in capsys.readouterr().err
