"""ROS bridge (issue 6): Controller logic without ROS, and a ROS 1 end-to-end drive.

The end-to-end test starts a ROS master on loopback, runs ``expertnav ros run --policy P`` as a
subprocess, and runs *this file* as a second subprocess (``--fake-robot``) that plays the
simulator as the robot: it publishes BatchSim's scan as a LaserScan (angle_min -pi/2, 1 deg) and
its pose as Odometry, sends a goal 3 m ahead, and steps the simulator at 10 Hz with the node's
/cmd_vel. It is skipped where rospy (Debian's python3-rospy, see .ci/ros_setup.sh) or rosmaster
is missing.

The policy is a hand-constructed actor (no trained policy exists at test time): the paper's
actor network with weights set so that it is a go-to-goal controller, v = (tanh(b - 1.5 |theta|)
+ 1) / 2 (0.6 m/s when facing the goal) and w = tanh(2 theta); it ignores the lidar, so it is
driven in an obstacle-free world (``simrobot.go_to_goal_actor``).

The closed loop (:func:`test_ros1_closed_loop_matches_the_simulator`) runs
``tests/deploy/simrobot.py --ros 1`` as the robot instead, in lockstep, with the actor that also
steers away from what its lidar sees, past a pillar: the episode must end as the same policy's
episode in the simulator driven directly (``simrobot.compare``), as the ROS 2 node's does.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

if __name__ == "__main__":  # run as the fake robot: tests/deploy (simrobot.py) is not on sys.path then
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import simrobot  # noqa: E402
from expertnav.core.checkpoint import save_policy_checkpoint  # noqa: E402
from expertnav.core.config import SimConfig
from expertnav.method.config import Config
from expertnav.core.constants import action_to_command
from expertnav.deploy.ros.controller import ControlOutput, Controller
from expertnav.deploy.ros.node import StopGate, goal_fields, odom_fields, scan_fields, yaw_from_quaternion
from expertnav.deploy.policies import load_policy
from expertnav.deploy.runtime import Policy
from simrobot import empty_world, go_to_goal_actor, scan_message_fields

REPO = Path(__file__).resolve().parents[3]
START = (2.0, 5.0, 0.0)
GOAL = (5.0, 5.0)  # 3 m ahead


# ----------------------------------------------------------------------------- the policy
@pytest.fixture(scope="module")
def policy_files(tmp_path_factory):
    """The go-to-goal actor as a run folder with a checkpoint ("run"), exported to ONNX ("onnx")
    where onnxruntime is installed."""
    d = tmp_path_factory.mktemp("gtg")
    save_policy_checkpoint(d / "checkpoints" / "latest.pt", go_to_goal_actor(), Config(), None)
    files = {"run": d}
    try:
        import onnxruntime  # noqa: F401

        from expertnav.deploy.export import export_onnx

        files["onnx"] = export_onnx(d, d / "go_to_goal.onnx")
    except ImportError:
        pass
    return files


@pytest.fixture(scope="module")
def policy_path(policy_files):
    """The ONNX export where onnxruntime is installed, else the run folder."""
    return policy_files.get("onnx", policy_files["run"])


def sim_scan_message_fields(scan180: np.ndarray) -> dict:
    """BatchSim's 180 beams as LaserScan fields: angle_min -pi/2, 1 deg, no return as +inf."""
    return scan_message_fields(scan180)


def test_go_to_goal_actor():
    actor = go_to_goal_actor()
    obs = torch.zeros(4, 24)
    obs[:, :20] = 5.0
    obs[:, 21] = torch.tensor([0.0, 0.5, -0.5, 3.0])
    vw = action_to_command(actor(obs)).detach().numpy()
    assert abs(vw[0, 0] - 0.6) < 1e-6 and vw[0, 1] == 0.0
    assert vw[1, 1] > 0.7 and vw[2, 1] < -0.7 and vw[3, 0] < 0.01


# ----------------------------------------------------------------------------- Controller (no ROS)
class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class StubPolicy:
    """Records its calls; drives at (0.5, 0.1)."""

    def __init__(self):
        self.calls = []

    def act(self, ranges, angle_min, angle_increment, pose, goal, last_cmd, **kw):
        self.calls.append(dict(pose=pose, goal=goal, last_cmd=last_cmd, kw=kw))
        return 0.5, 0.1

    @staticmethod
    def goal_reached(pose, goal):
        return Policy.goal_reached(pose, goal)


def _fed(policy=None, stale_s=0.5):
    clock = FakeClock()
    c = Controller(policy or StubPolicy(), stale_s=stale_s, clock=clock)
    c.update_scan(np.full(180, 5.0), -math.pi / 2, math.pi / 180)
    c.update_odom(0.0, 0.0, 0.0, frame="odom")
    return c, clock


def test_controller_no_goal_stops():
    c, _ = _fed()
    out = c.step()
    assert out.stopped and not out.goal_reached and out.status.startswith("idle")


def test_controller_waits_for_inputs():
    c = Controller(StubPolicy(), clock=FakeClock())
    c.set_goal(3.0, 0.0)
    assert c.step().status == "waiting: no odometry"
    c.update_odom(0.0, 0.0, 0.0)
    assert c.step().status == "waiting: no scan"
    c.update_scan(np.full(180, 5.0), -math.pi / 2, math.pi / 180)
    assert c.step().status == "driving"


def test_controller_drives_and_passes_last_cmd():
    pol = StubPolicy()
    c, clock = _fed(pol)
    c.set_goal(3.0, 0.0, frame="odom")
    out = c.step()
    assert (out.v, out.w, out.status, out.goal_reached) == (0.5, 0.1, "driving", False)
    clock.t += 0.1
    c.step()
    assert pol.calls[0]["last_cmd"] == (0.0, 0.0) and pol.calls[1]["last_cmd"] == (0.5, 0.1)


@pytest.mark.parametrize("which", ["scan", "odometry"])
def test_controller_stale_inputs_stop(which):
    pol = StubPolicy()
    c, clock = _fed(pol, stale_s=0.5)
    c.set_goal(3.0, 0.0)
    assert not c.step().stopped
    clock.t += 0.4
    if which == "scan":
        c.update_odom(0.1, 0.0, 0.0)
    else:
        c.update_scan(np.full(180, 5.0), -math.pi / 2, math.pi / 180)
    assert not c.step().stopped  # the other input is 0.4 s old: still fresh
    clock.t += 0.2  # now 0.6 s
    out = c.step()
    assert out.stopped and out.status == f"stale: {which}" and not out.goal_reached
    assert c.last_cmd == (0.0, 0.0)
    n = len(pol.calls)
    c.update_scan(np.full(180, 5.0), -math.pi / 2, math.pi / 180)
    c.update_odom(0.1, 0.0, 0.0)
    out = c.step()
    assert not out.stopped and len(pol.calls) == n + 1
    assert pol.calls[-1]["last_cmd"] == (0.0, 0.0)  # after a stop the previous command is zero


def test_controller_goal_reached_latches():
    c, clock = _fed()
    c.set_goal(0.2, 0.1)  # within 0.3 m
    out = c.step()
    assert out.stopped and out.goal_reached and out.status == "goal reached"
    c.update_odom(2.0, 0.0, 0.0)  # pushed away: still done until a new goal
    assert c.step().goal_reached
    c.set_goal(3.0, 0.0)
    out = c.step()
    assert not out.goal_reached and out.status == "driving"


def test_controller_refuses_unusable_and_frame_mismatch(policy_path):
    c, clock = _fed(load_policy(policy_path))
    c.set_goal(3.0, 0.0, frame="odom")
    assert c.step().status == "driving"
    c.update_scan(np.full(180, np.nan), -math.pi / 2, math.pi / 180)
    out = c.step()
    assert out.stopped and out.status == "refused: unusable input" and "invalid" in out.detail
    c.update_scan(np.full(180, 5.0), -math.pi / 2, math.pi / 180)
    c.update_odom(np.nan, 0.0, 0.0, frame="odom")
    assert c.step().status == "refused: unusable input"
    c.update_odom(0.0, 0.0, 0.0, frame="odom")
    c.set_goal(3.0, 0.0, frame="map")
    out = c.step()
    assert out.stopped and out.status == "refused: goal frame"
    c.set_goal(3.0, 0.0, frame="/odom")  # a leading slash is the same frame
    assert c.step().status == "driving"


def test_controller_goal_frame_without_odometry_frame_is_refused():
    c = Controller(StubPolicy(), clock=FakeClock())
    c.update_scan(np.full(180, 5.0), -math.pi / 2, math.pi / 180)
    c.update_odom(0.0, 0.0, 0.0, frame="")  # an odometry that names no frame
    c.set_goal(3.0, 0.0, frame="map")  # cannot be checked to be the same frame: refused
    assert c.step().status == "refused: goal frame"
    c.set_goal(3.0, 0.0, frame="")  # neither names one: taken as the same
    assert c.step().status == "driving"


def test_controller_stops_for_an_obstacle_inside_the_threshold(policy_path):
    c, _ = _fed(load_policy(policy_path))
    c.set_goal(3.0, 0.0, frame="odom")
    r = np.full(180, 5.0)
    r[88:92] = 0.2
    c.update_scan(r, -math.pi / 2, math.pi / 180)
    out = c.step()
    assert out.stopped and out.status == "stop: obstacle" and "0.20 m" in out.detail
    r[88:92] = 1.0
    c.update_scan(r, -math.pi / 2, math.pi / 180)
    assert c.step().status == "driving"


def test_controller_forgets_its_last_command_when_the_policy_fails():
    """The node sends zero when step() raises; the next observation's (v, w)_{t-1} must be zero too."""
    class Flaky(StubPolicy):
        def act(self, *a, **kw):
            out = super().act(*a, **kw)
            if len(self.calls) == 2:
                raise RuntimeError("onnxruntime hiccup")
            return out

    pol = Flaky()
    c, _ = _fed(pol)
    c.set_goal(3.0, 0.0, frame="odom")
    assert c.step().status == "driving" and c.last_cmd == (0.5, 0.1)
    with pytest.raises(RuntimeError):
        c.step()
    assert c.last_cmd == (0.0, 0.0)
    c.step()
    assert pol.calls[-1]["last_cmd"] == (0.0, 0.0)


@pytest.mark.parametrize("free", [False, True])
def test_controller_passes_the_over_range_choice(free):
    pol = StubPolicy()
    c = Controller(pol, clock=FakeClock(), over_range_free=free)
    c.update_scan(np.full(180, 5.0), -math.pi / 2, math.pi / 180, range_max=4.0)
    c.update_odom(0.0, 0.0, 0.0)
    c.set_goal(3.0, 0.0)
    c.step()
    assert pol.calls[0]["kw"].get("over_range_free", False) is free


def test_controller_closed_loop_in_simulator(policy_path):
    """Controller + Policy drive BatchSim to a goal 3 m ahead (what the ROS test does, without ROS)."""
    from expertnav.core.sim import BatchSim

    sim = BatchSim(empty_world(), 1, SimConfig(lidar_noise=0.0))
    sim.reset(start=[START], goal=[GOAL])
    clock = FakeClock()
    c = Controller(load_policy(policy_path), clock=clock)
    c.set_goal(*GOAL)
    for step in range(200):
        c.update_scan(**sim_scan_message_fields(sim.scan[0]))
        c.update_odom(*sim.pose[0])
        out = c.step()
        if out.goal_reached:
            break
        res = sim.step(np.array([[out.v, out.w]]))
        clock.t += 0.1
        assert not res.collision[0]
    assert out.goal_reached and out.stopped
    assert sim.obs[0, 20] < 0.3 and step < 80


def test_message_conversions():
    q = SimpleNamespace(x=0.0, y=0.0, z=math.sin(0.7 / 2), w=math.cos(0.7 / 2))
    assert abs(yaw_from_quaternion(q) - 0.7) < 1e-12
    odom = SimpleNamespace(header=SimpleNamespace(frame_id="odom"),
                           pose=SimpleNamespace(pose=SimpleNamespace(position=SimpleNamespace(x=1.0, y=2.0, z=0.0),
                                                                     orientation=q)))
    f = odom_fields(odom)
    assert (f["x"], f["y"], f["frame"]) == (1.0, 2.0, "odom") and abs(f["yaw"] - 0.7) < 1e-12
    goal = SimpleNamespace(header=SimpleNamespace(frame_id="odom"),
                           pose=SimpleNamespace(position=SimpleNamespace(x=3.0, y=-1.0, z=0.0)))
    assert goal_fields(goal) == {"x": 3.0, "y": -1.0, "frame": "odom"}
    scan = SimpleNamespace(ranges=(1.0, 2.0), angle_min=-1.0, angle_increment=0.5, angle_max=-0.5, range_min=0.1,
                           range_max=10.0)
    assert scan_fields(scan)["angle_max"] == -0.5
    turned = scan_fields(scan, yaw_offset=math.pi)  # a lidar facing backwards
    assert turned["angle_min"] == -1.0 + math.pi and turned["angle_max"] == -0.5 + math.pi


def test_stop_gate_sends_stops_for_a_while_then_goes_quiet():
    """Zeros for hold_ticks after each stop, then nothing (teleop may drive), every driving tick."""
    gate = StopGate(hold_ticks=3)
    drive, stop = ControlOutput(0.5, 0.0, False, "driving"), ControlOutput(0.0, 0.0, False, "idle: no goal")
    seq = [stop] * 5 + [drive] * 2 + [stop] * 4 + [drive]
    assert [gate.send(o) for o in seq] == [True] * 3 + [False] * 2 + [True] * 2 + [True] * 3 + [False] + [True]


def test_node_loop_reports_status_changes_and_stops_on_a_failing_policy():
    """The tick both nodes run: the status line only when it changes, a raising policy a stop."""
    from expertnav.deploy.ros.controller import NodeLoop

    class Failing(StubPolicy):
        def act(self, *a, **kw):
            super().act(*a, **kw)
            if len(self.calls) >= 3:
                raise RuntimeError("onnxruntime hiccup")
            return 0.5, 0.1

    c, clock = _fed(Failing())
    loop = NodeLoop(c, rate=10.0)
    t = loop.tick()
    assert (t.status, t.send_cmd, t.out.stopped) == ("idle: no goal", True, True)
    assert loop.tick().status is None  # unchanged
    c.set_goal(3.0, 0.0)
    t = loop.tick()
    assert t.status == "driving (goal 3.00 m away)" and t.send_cmd and (t.out.v, t.out.w) == (0.5, 0.1)
    assert loop.tick().status is None
    t = loop.tick()  # the third call raises: a stop, not the last command
    assert t.out.stopped and t.status.startswith("error (RuntimeError(") and t.send_cmd
    assert c.last_cmd == (0.0, 0.0)


@pytest.mark.parametrize("rate, stale, words", [(0.0, 0.5, "rate must be > 0 Hz"), (float("nan"), 0.5, "rate"),
                                                (10.0, 0.0, "stale must be > 0 s")])
def test_node_options_are_checked(rate, stale, words):
    from expertnav.deploy.ros.controller import check_node_options, check_scan_yaw_offset

    with pytest.raises(ValueError, match=words):
        check_node_options(rate, stale)
    with pytest.raises(ValueError, match="finite angle"):
        check_scan_yaw_offset(float("inf"))
    with pytest.warns(UserWarning, match="trained at 10 Hz"):
        check_node_options(20.0, 0.5)


@pytest.mark.parametrize("scale", [1.0, 2.0, 1.001, 0.5])
def test_yaw_of_an_unnormalised_quaternion(scale):
    for yaw in (0.7, -2.5, 3.1):
        q = SimpleNamespace(x=0.0, y=0.0, z=scale * math.sin(yaw / 2), w=scale * math.cos(yaw / 2))
        assert abs(yaw_from_quaternion(q) - yaw) < 1e-12


@pytest.mark.parametrize("q", [(0.0, 0.0, 0.0, 0.0), (0.0, 0.0, float("nan"), 1.0)])
def test_yaw_of_no_rotation_is_refused(q):
    with pytest.raises(ValueError, match="not a rotation"):
        yaw_from_quaternion(SimpleNamespace(x=q[0], y=q[1], z=q[2], w=q[3]))


# ----------------------------------------------------------------------------- ROS end to end
@pytest.mark.slow
def test_ros1_closed_loop_matches_the_simulator(tmp_path):
    """The ROS 1 node over a real rosmaster drives the simulator past a pillar as the policy does
    driving it directly: same outcome, path within simrobot.PATH_TOL_M, goal within STEPS_TOL."""
    pytest.importorskip("onnxruntime")
    onnx = simrobot.save_policy(simrobot.avoiding_actor(), tmp_path / "avoid")
    pol = load_policy(onnx)
    ref = simrobot.reference_episode(pol)
    assert ref["outcome"] == "goal", ref["outcome"]
    res, text = _node_and_robot(tmp_path, [str(onnx)], [str(REPO / "tests/deploy/simrobot.py"), "--ros", "1"])
    other = simrobot.other_state_decisions(pol, res)
    bad = simrobot.compare(res, ref, other)
    assert not bad, (bad, f"{other} commands decided on another state", text)
    assert res["reached_at_end"] and any(s.startswith("goal reached") for s in res["statuses"]), res["statuses"]
    assert res["after"] and all(v == w == 0.0 for v, w in res["after"]) and 8 <= len(res["after"]) <= 12, res["after"]


@pytest.mark.slow
@pytest.mark.parametrize("route", ["path", "map"])
def test_ros1_route_closed_loop_drives_the_path_to_its_end(tmp_path, route):
    """Over a real rosmaster: a nav_msgs/Path on /plan (as move_base's global planner would send
    it, in odom), or the node's own plan on a latched /map with ``--plan-on-map``, driven from
    expert_hall's corridor through a doorway as the controller drives the simulator directly."""
    pytest.importorskip("onnxruntime")
    onnx = simrobot.save_policy(simrobot.avoiding_actor(), tmp_path / "avoid")
    pol = load_policy(onnx)
    ref = simrobot.controller_episode(pol, route)
    assert ref["outcome"] == "goal", ref["outcome"]
    res, text = _node_and_robot(tmp_path, [str(onnx), *(["--plan-on-map"] if route == "map" else [])],
                                [str(REPO / "tests/deploy/simrobot.py"), "--ros", "1", "--route", route])
    bad = simrobot.compare(res, ref, 0, start=simrobot.HALL_START, goal=simrobot.HALL_GOAL)
    assert not bad, (bad, text)
    assert max(p[1] for p in res["poses"]) > 5.0  # through the doorway, into the hall
    assert res["reached_at_end"] and any(s.startswith("goal reached") for s in res["statuses"]), res["statuses"]
    assert res["after"] and all(v == w == 0.0 for v, w in res["after"]) and 8 <= len(res["after"]) <= 12, res["after"]


def _node_and_robot(tmp_path, node_args: list, robot_cmd: list) -> tuple[dict, str]:
    """Over a fresh rosmaster: `expertnav ros run --policy *node_args` and the robot script
    ``robot_cmd`` (a simulated robot writing its result JSON to ``--out``) until the robot is done;
    the node must still be running then. Returns (the robot's result, the robot's and node's logs)."""
    env, port, logs, master = _ros_session(tmp_path, "robot")
    node = None
    out = tmp_path / "robot.json"
    try:
        _wait_port(port, master)
        node = subprocess.Popen([sys.executable, "-m", "expertnav.cli", "ros", "run", "--policy", *node_args],
                                env=env, cwd=REPO, stdout=logs["node"], stderr=subprocess.STDOUT)
        robot = subprocess.run([sys.executable, *robot_cmd, "--out", str(out), "--timeout", "45"], env=env, cwd=REPO,
                               stdout=logs["robot"], stderr=subprocess.STDOUT, timeout=75)
        for f in logs.values():
            f.flush()
        text = "\n".join(f"--- {k}\n{(tmp_path / f'{k}.log').read_text()[-3000:]}" for k in ("robot", "node"))
        assert robot.returncode == 0 and out.is_file(), text
        assert node.poll() is None, text  # the node is still running
    finally:
        if node is not None:
            _stop(node)
        _stop(master)
        for f in logs.values():
            f.close()
    return json.loads(out.read_text()), text


def _ros_ready() -> str:
    # checked in a child process, so that this one's sys.path stays as it is
    probe = "import sys; from expertnav.deploy.ros import ros_available; sys.exit(0 if ros_available() else 1)"
    if subprocess.run([sys.executable, "-c", probe], cwd=REPO, capture_output=True).returncode != 0:
        return "rospy / ROS message packages are not importable (run .ci/ros_setup.sh)"
    if shutil.which("rosmaster") is None:
        return "rosmaster is not installed (python3-rosmaster)"
    return ""


def test_ros1_messages_come_from_debian_beside_ros2_wheels():
    """The ros2 extra's wheels install std_msgs, sensor_msgs, ... into the venv; a ROS 1 process
    must still get Debian's genpy messages (rospy fails on ROS 2's rosgraph_msgs), and one that
    already imported ROS 2's is told so instead of mixing them."""
    why = _ros_ready()
    if why:
        pytest.skip(why)
    probe = ("import sys, std_msgs.msg as m, sensor_msgs.msg as s; from expertnav.deploy.ros import import_rospy; "
             "import_rospy(); print(m.__file__, s.__file__)")
    if subprocess.run([sys.executable, "-c", "import std_msgs.msg"], cwd=REPO, capture_output=True).returncode:
        probe = "print('no ROS 2 messages')"
    code = ("from expertnav.deploy.ros import import_rospy, DEBIAN_DIST_PACKAGES as D; import_rospy(); "
            "import std_msgs.msg, sensor_msgs.msg, rosgraph_msgs.msg, numpy; "
            "assert all(m.__file__.startswith(D) for m in (std_msgs, sensor_msgs, rosgraph_msgs)), std_msgs.__file__; "
            "assert not numpy.__file__.startswith(D), numpy.__file__")
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([sys.executable, "-c", probe], cwd=REPO, capture_output=True, text=True)
    if "no ROS 2 messages" not in r.stdout:  # ROS 2's were imported first: a clear ImportError
        assert r.returncode != 0 and "ROS 1 and ROS 2 messages cannot share a process" in r.stderr, r.stderr


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_port(port: int, proc: subprocess.Popen, timeout: float = 15.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise RuntimeError(f"rosmaster exited with {proc.returncode}")
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.1)
    raise RuntimeError("rosmaster did not open its port")


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


def _ros_session(tmp_path, peer: str):
    """Skip without ROS; else a master on a free loopback port: (env, port, logs, master process),
    with log files for the master, the node and ``peer``."""
    why = _ros_ready()
    if why:
        pytest.skip(why)
    port = _free_port()
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_IP="127.0.0.1",
               ROS_HOME=str(tmp_path / "ros_home"), ROS_LOG_DIR=str(tmp_path / "ros_log"), PYTHONUNBUFFERED="1")
    env.pop("ROS_HOSTNAME", None)
    logs = {k: open(tmp_path / f"{k}.log", "w") for k in ("master", "node", peer)}
    master = subprocess.Popen(["rosmaster", "--core", "-p", str(port)], env=env, stdout=logs["master"],
                              stderr=subprocess.STDOUT)
    return env, port, logs, master


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["onnx", "run"])
def test_ros_node_drives_fake_robot_to_goal(policy_files, kind, tmp_path):
    """--policy takes an ONNX export (the runtime, no torch) or a run folder (TorchPolicy)."""
    if kind not in policy_files:
        pytest.skip("onnxruntime is not installed")
    res, text = _node_and_robot(tmp_path, [str(policy_files[kind])], [__file__, "--fake-robot"])
    assert res["reached_sim"], (res, text)  # the simulator says the robot is within 0.3 m of the goal
    assert res["reached_msg"], (res, text)  # the node said so on /expertnav/goal_reached
    assert not res["collision"], res
    assert res["stale_stop"], (res, text)  # inputs paused for 1 s: the node sent zero commands
    assert res["stopped_after_goal"], res  # and zero after the goal
    assert res["cmd_msgs"] > 30 and res["max_v"] > 0.3, res
    assert any(s.startswith("stale") for s in res["statuses"]), res
    assert any(s.startswith("goal reached") for s in res["statuses"]), res


def _fake_rospy(monkeypatch, shutdown: bool):
    """A stand-in rospy whose init_node fails as Debian's does with no master: ROSInitException
    ('Failed to initialize time'), after Ctrl-C (``shutdown``) or not. Message modules are stubs."""
    import types

    import expertnav.deploy.ros

    class ROSException(Exception):
        pass

    class ROSInitException(ROSException):
        pass

    class ROSInterruptException(ROSException, KeyboardInterrupt):
        pass

    def init_node(name):
        raise ROSInitException("Failed to initialize time. Please check logs for additional details")

    rospy = types.SimpleNamespace(ROSException=ROSException, ROSInterruptException=ROSInterruptException,
                                  init_node=init_node, is_shutdown=lambda: shutdown)
    monkeypatch.setattr(expertnav.deploy.ros, "import_rospy", lambda: rospy)
    names = {"geometry_msgs": ("PoseStamped", "Twist"), "nav_msgs": ("Odometry", "Path", "OccupancyGrid"),
             "sensor_msgs": ("LaserScan",),
             "std_msgs": ("Bool", "String")}
    for pkg, classes in names.items():
        msg = types.ModuleType(f"{pkg}.msg")
        for c in classes:
            setattr(msg, c, type(c, (), {}))
        top = types.ModuleType(pkg)
        top.msg = msg
        monkeypatch.setitem(sys.modules, pkg, top)
        monkeypatch.setitem(sys.modules, f"{pkg}.msg", msg)
    monkeypatch.setenv("ROS_MASTER_URI", "http://127.0.0.1:9")
    monkeypatch.setitem(sys.modules, "rosgraph", None)  # the message falls back to ROS_MASTER_URI


def _exit_code(argv) -> int:
    from expertnav.cli import main

    try:
        return main(argv)
    except SystemExit as e:
        return e.code


def test_ros_run_without_master_fails_in_one_line(policy_path, monkeypatch, capsys):
    """Ctrl-C while rospy waits for a master, or init_node failing: a one-line message, no traceback."""
    argv = ["ros", "run", "--policy", str(policy_path)]
    _fake_rospy(monkeypatch, shutdown=True)
    assert _exit_code(argv) == 130
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [err.strip()] and err.startswith("expertnav: interrupted: ")
    assert "no ROS master answered at http://127.0.0.1:9" in err
    _fake_rospy(monkeypatch, shutdown=False)
    assert _exit_code(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("expertnav: error: the ROS node did not start: Failed to initialize time")
    assert "http://127.0.0.1:9" in err and len(err.strip().splitlines()) == 1

    import expertnav.deploy.ros.node

    def interrupted(**kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(expertnav.deploy.ros.node, "run_node", interrupted)  # Ctrl-C anywhere else
    assert _exit_code(argv) == 130 and capsys.readouterr().err == "expertnav: interrupted\n"


@pytest.mark.parametrize("extra, want", [([], (None, None)),
                                         (["--scan-yaw-offset", "3.14159", "--over-range-free"], (3.14159, True))])
def test_ros_run_passes_the_lidar_options(policy_path, monkeypatch, extra, want):
    """Unset, the node reads its ROS parameters; given, the options win."""
    import expertnav.deploy.ros.node

    seen = {}
    monkeypatch.setattr(expertnav.deploy.ros.node, "run_node", lambda **kw: seen.update(kw))
    assert _exit_code(["ros", "run", "--policy", str(policy_path)] + extra) == 0
    assert (seen["scan_yaw_offset"], seen["over_range_free"]) == want


@pytest.mark.slow
def test_ros_run_ctrl_c_without_master(policy_path, tmp_path):
    """The real thing: `expertnav ros run` with nothing at ROS_MASTER_URI waits for a master; SIGINT ends it
    with exit status 130 and one line on stderr (it printed a ROSInitException traceback)."""
    why = _ros_ready()
    if why:
        pytest.skip(why)
    port = _free_port()  # nothing listens there
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_IP="127.0.0.1",
               ROS_HOME=str(tmp_path / "ros_home"), ROS_LOG_DIR=str(tmp_path / "ros_log"), PYTHONUNBUFFERED="1")
    env.pop("ROS_HOSTNAME", None)
    out, err = tmp_path / "stdout.log", tmp_path / "stderr.log"
    with open(out, "w") as fo, open(err, "w") as fe:
        node = subprocess.Popen([sys.executable, "-m", "expertnav.cli", "ros", "run", "--policy", str(policy_path)],
                                env=env, cwd=REPO, stdout=fo, stderr=fe)
        try:
            end = time.monotonic() + 90
            while "Unable to register with master" not in out.read_text() and time.monotonic() < end:
                assert node.poll() is None, err.read_text()
                time.sleep(0.2)
            assert "Unable to register with master" in out.read_text(), "the node never tried the master"
            node.send_signal(signal.SIGINT)
            rc = node.wait(timeout=60)
        finally:
            _stop(node)
    text = err.read_text()
    assert rc == 130, text
    assert "Traceback" not in text and text.strip().splitlines()[-1].startswith(
        f"expertnav: interrupted: no ROS master answered at http://127.0.0.1:{port}"), text


@pytest.mark.slow
def test_ros_node_sends_zero_on_shutdown(policy_path, tmp_path):
    """Ctrl-C while driving: the last /cmd_vel the base gets is zero (rospy closes its publishers
    before is_shutdown() turns true, so only a shutdown hook can still send it)."""
    env, port, logs, master = _ros_session(tmp_path, "listener")
    node = listener = None
    try:
        _wait_port(port, master)
        node = subprocess.Popen([sys.executable, "-m", "expertnav.cli", "ros", "run", "--policy", str(policy_path)],
                                env=env, cwd=REPO, stdout=logs["node"], stderr=subprocess.STDOUT)
        out, driving = tmp_path / "listener.json", tmp_path / "driving"
        listener = subprocess.Popen([sys.executable, __file__, "--listen", "--out", str(out), "--timeout", "40"],
                                    env=env, cwd=REPO, stdout=logs["listener"], stderr=subprocess.STDOUT)
        end = time.monotonic() + 40
        while not driving.exists() and time.monotonic() < end and listener.poll() is None:
            time.sleep(0.05)
        assert driving.exists(), (tmp_path / "node.log").read_text()[-3000:]
        time.sleep(0.5)  # a few driving commands
        node.send_signal(signal.SIGINT)
        node.wait(timeout=15)
        listener.wait(timeout=30)
        for f in logs.values():
            f.flush()
        text = "\n".join(f"--- {k}\n{(tmp_path / f'{k}.log').read_text()[-3000:]}" for k in ("listener", "node"))
        res = json.loads(out.read_text())
        assert res["max_v"] > 0.3, (res, text)  # it was driving
        assert res["last"] == [0.0, 0.0], (res, text)  # and the last command is a stop
    finally:
        for p in (listener, node):
            if p is not None:
                _stop(p)
        _stop(master)
        for f in logs.values():
            f.close()


def listener(out_path: str, timeout: float) -> int:
    """Feed the node a still robot with a goal 3 m ahead; record /cmd_vel until it goes quiet."""
    from expertnav.deploy.ros import import_rospy

    rospy = import_rospy()
    from geometry_msgs.msg import PoseStamped, Twist
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import LaserScan

    rospy.init_node("listener", disable_signals=True)
    state = {"last": None, "t": None, "max_v": 0.0}

    def on_cmd(m):
        state["last"], state["t"] = [m.linear.x, m.angular.z], time.monotonic()
        state["max_v"] = max(state["max_v"], m.linear.x)
        if m.linear.x > 0.3:
            Path(out_path).with_name("driving").touch()

    rospy.Subscriber("/cmd_vel", Twist, on_cmd, queue_size=10)
    pub_scan = rospy.Publisher("/scan", LaserScan, queue_size=1)
    pub_odom = rospy.Publisher("/odom", Odometry, queue_size=1)
    pub_goal = rospy.Publisher("/move_base_simple/goal", PoseStamped, queue_size=1, latch=True)
    g = PoseStamped()
    g.header.frame_id, g.pose.position.x, g.pose.orientation.w = "odom", 3.0, 1.0
    pub_goal.publish(g)
    f = sim_scan_message_fields(np.full(180, 5.0))
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        s = LaserScan()
        s.header.frame_id = "base_link"
        s.angle_min, s.angle_max, s.angle_increment = f["angle_min"], f["angle_max"], f["angle_increment"]
        s.range_min, s.range_max, s.ranges = f["range_min"], f["range_max"], f["ranges"].tolist()
        pub_scan.publish(s)
        o = Odometry()
        o.header.frame_id, o.pose.pose.orientation.w = "odom", 1.0
        pub_odom.publish(o)
        time.sleep(0.1)
        if state["t"] is not None and state["max_v"] > 0.3 and time.monotonic() - state["t"] > 2.0:
            break  # the node is gone
    Path(out_path).write_text(json.dumps({"last": state["last"], "max_v": state["max_v"]}))
    rospy.signal_shutdown("done")
    return 0


# ----------------------------------------------------------------------------- the fake robot
def fake_robot(out_path: str, timeout: float) -> int:
    """Play the simulator as the robot over ROS topics (run as a subprocess of the test)."""
    from expertnav.deploy.ros import import_rospy
    from expertnav.core.sim import BatchSim

    rospy = import_rospy()
    from geometry_msgs.msg import PoseStamped, Twist
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import LaserScan
    from std_msgs.msg import Bool, String

    rospy.init_node("fake_robot", disable_signals=True)
    sim = BatchSim(empty_world(), 1, SimConfig(lidar_noise=0.0))
    sim.reset(start=[START], goal=[GOAL])
    state = {"cmd": (0.0, 0.0), "cmd_msgs": 0, "reached": False, "statuses": []}

    def on_cmd(m):
        state["cmd"] = (m.linear.x, m.angular.z)
        state["cmd_msgs"] += 1

    def on_reached(m):
        state["reached"] = state["reached"] or bool(m.data)

    def on_status(m):
        state["statuses"].append(m.data)

    pub_scan = rospy.Publisher("/scan", LaserScan, queue_size=1)
    pub_odom = rospy.Publisher("/odom", Odometry, queue_size=1)
    pub_goal = rospy.Publisher("/move_base_simple/goal", PoseStamped, queue_size=1, latch=True)
    sub_cmd = rospy.Subscriber("/cmd_vel", Twist, on_cmd, queue_size=1)
    rospy.Subscriber("/expertnav/goal_reached", Bool, on_reached, queue_size=10)
    rospy.Subscriber("/expertnav/status", String, on_status, queue_size=10)

    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end and not (pub_scan.get_num_connections() and pub_odom.get_num_connections()
                                            and pub_goal.get_num_connections() and sub_cmd.get_num_connections()):
        time.sleep(0.05)

    def publish():
        now = rospy.Time.now()
        f = sim_scan_message_fields(sim.scan[0])
        s = LaserScan()
        s.header.stamp, s.header.frame_id = now, "base_link"
        s.angle_min, s.angle_max, s.angle_increment = f["angle_min"], f["angle_max"], f["angle_increment"]
        s.scan_time, s.time_increment = 0.1, 0.0
        s.range_min, s.range_max = f["range_min"], f["range_max"]
        s.ranges = f["ranges"].tolist()
        pub_scan.publish(s)
        o = Odometry()
        o.header.stamp, o.header.frame_id, o.child_frame_id = now, "odom", "base_link"
        x, y, yaw = sim.pose[0]
        o.pose.pose.position.x, o.pose.pose.position.y = x, y
        o.pose.pose.orientation.z, o.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        pub_odom.publish(o)

    g = PoseStamped()
    g.header.stamp, g.header.frame_id = rospy.Time.now(), "odom"
    g.pose.position.x, g.pose.position.y = GOAL
    g.pose.orientation.w = 1.0
    pub_goal.publish(g)

    res = {"reached_sim": False, "reached_msg": False, "collision": False, "stale_stop": False,
           "stopped_after_goal": False, "steps": 0, "max_v": 0.0}
    tick, pause, after_goal = 0, (12, 22), 0
    rate = rospy.Rate(10)
    while time.monotonic() < t_end and not rospy.is_shutdown():
        paused = pause[0] <= tick < pause[1]  # 1 s without scan and odometry
        if not paused:
            publish()
        rate.sleep()
        v, w = state["cmd"]
        if paused and tick >= pause[0] + 8 and (v, w) == (0.0, 0.0):
            res["stale_stop"] = True
        r = sim.step(np.array([[v, w]]))
        res["max_v"] = max(res["max_v"], v)
        res["collision"] |= bool(r.collision[0])
        res["reached_sim"] |= bool(r.goal[0])
        tick += 1
        if state["reached"]:
            res["reached_msg"] = True
            after_goal += 1
            if after_goal >= 5:
                res["stopped_after_goal"] = state["cmd"] == (0.0, 0.0)
                break
    res.update(steps=tick, cmd_msgs=state["cmd_msgs"], statuses=state["statuses"], final_pose=sim.pose[0].tolist(),
               final_delta=float(sim.obs[0, 20]))
    Path(out_path).write_text(json.dumps(res))
    rospy.signal_shutdown("done")
    return 0


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--fake-robot", action="store_true")
    mode.add_argument("--listen", action="store_true")
    ap.add_argument("--out", required=True)
    ap.add_argument("--timeout", type=float, default=45.0)
    a = ap.parse_args()
    sys.exit(fake_robot(a.out, a.timeout) if a.fake_robot else listener(a.out, a.timeout))
