"""The nodes' controller with a path (nav_msgs/Path) and with planning on a map, without ROS:
the waypoint handed to the policy, the path's end as the goal, frames, and closed loops that
drive the simulator through a doorway of expert_hall."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

import simrobot as sr
from expertnav.deploy.ros.controller import Controller, path_fields
from expertnav.deploy.runtime import Policy

L_PATH = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]])
START, GOAL = (2.0, 2.0, 0.0), (4.7, 6.5)  # in the corridor of expert_hall; through a doorway into the hall


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class StubPolicy:
    """Records the goals it is handed; drives at (0.5, 0.0)."""

    def __init__(self) -> None:
        self.goals: list = []

    def act(self, ranges, angle_min, angle_increment, pose, goal, last_cmd, **kw):
        self.goals.append(tuple(goal))
        return 0.5, 0.0

    goal_reached = staticmethod(Policy.goal_reached)


def _fed(**kw):
    pol, clock = StubPolicy(), Clock()
    c = Controller(pol, clock=clock, **kw)
    c.update_scan(np.full(180, 5.0), -math.pi / 2, math.pi / 180)
    c.update_odom(0.0, 0.0, 0.0, frame="odom")
    return c, pol, clock


def test_the_policy_is_handed_the_waypoint_and_the_path_end_is_the_goal():
    c, pol, _ = _fed(lookahead=1.0)
    c.set_path(L_PATH, frame="odom")
    out = c.step()
    assert out.status == "driving" and np.allclose(pol.goals[-1], (1.0, 0.0)) and "8.00 m left" in out.detail
    c.update_odom(3.6, 0.1, 0.0, frame="odom")
    c.step()
    assert np.allclose(pol.goals[-1], (4.0, 0.6))
    c.update_odom(4.0, 3.8, 1.57, frame="odom")
    out = c.step()
    assert out.goal_reached and out.stopped and out.status == "goal reached"
    c.update_odom(0.0, 0.0, 0.0, frame="odom")  # pushed away: done until a new goal or path
    assert c.step().goal_reached
    c.set_goal(2.0, 0.0, frame="odom")  # a goal replaces the path
    out = c.step()
    assert out.status == "driving" and pol.goals[-1] == (2.0, 0.0) and out.detail == "goal 2.00 m away"


def test_a_path_in_another_frame_is_refused_and_an_empty_one_stops():
    c, pol, _ = _fed()
    c.set_path(L_PATH, frame="map")
    out = c.step()
    assert out.stopped and out.status == "refused: path frame"
    assert "'map' is not the odometry frame 'odom'" in out.detail
    assert not pol.goals
    c.set_path(L_PATH, frame="/odom")
    assert c.step().status == "driving"
    c.set_path(np.zeros((0, 2)), frame="odom")  # the planner found none
    out = c.step()
    assert out.stopped and out.status == "idle: empty path"
    with pytest.raises(ValueError, match="finite"):
        c.set_path([[0.0, 0.0], [1.0, np.nan]], frame="odom")


def test_stale_inputs_stop_a_robot_on_a_path():
    c, pol, clock = _fed()
    c.set_path(L_PATH, frame="odom")
    assert c.step().status == "driving"
    clock.t += 0.6  # no scan nor odometry since
    out = c.step()
    assert out.stopped and out.status == "stale: odometry" and len(pol.goals) == 1


def test_path_message_conversion():
    def pose(x, y, frame=""):
        return SimpleNamespace(header=SimpleNamespace(frame_id=frame),
                               pose=SimpleNamespace(position=SimpleNamespace(x=x, y=y, z=0.0)))

    msg = SimpleNamespace(header=SimpleNamespace(frame_id="odom"), poses=[pose(0.0, 1.0), pose(2.0, 3.0)])
    f = path_fields(msg)
    assert f["frame"] == "odom" and f["points"].tolist() == [[0.0, 1.0], [2.0, 3.0]]
    f = path_fields(SimpleNamespace(header=SimpleNamespace(frame_id=""), poses=[pose(1.0, 1.0, "odom")]))
    assert f["frame"] == "odom"  # the first pose's frame where the path names none
    f = path_fields(SimpleNamespace(header=SimpleNamespace(frame_id="odom"), poses=[]))
    assert f["points"].shape == (0, 2)


def test_map_planning_waits_for_a_map_and_refuses_an_unreachable_goal():
    pytest.importorskip("skimage")
    from expertnav.core.worlds.grid import OccupancyGrid
    from expertnav.deploy.ros.mapplan import MapPlanning

    mp = MapPlanning()
    c, pol, clock = _fed(map_planning=mp)
    c.update_odom(1.0, 1.0, 0.0, frame="odom")
    c.set_goal(3.0, 1.0, frame="map")
    assert c.step().status == "waiting: no map"
    data = np.zeros((40, 80), dtype=np.int8)  # 4 m x 2 m at 0.05 m, cut in two at x = 2 m
    data[:, 39:41] = 100
    mp.set_map(OccupancyGrid(data, 0.05), frame="map")
    out = c.step()
    assert out.stopped and out.status == "refused: no plan" and "cannot be reached" in out.detail
    data[:, 39:41] = 0
    mp.set_map(OccupancyGrid(data, 0.05), frame="map")  # the wall is gone: planned at the next try
    clock.t += 0.4
    assert c.step().status == "refused: no plan"  # not before a second has passed
    clock.t += 0.6
    c.update_scan(np.full(180, 5.0), -math.pi / 2, math.pi / 180)
    c.update_odom(1.0, 1.0, 0.0, frame="odom")
    out = c.step()
    assert out.status == "driving" and abs(pol.goals[-1][1] - 1.0) < 0.05 and pol.goals[-1][0] > 1.5
    c.set_goal(3.0, 1.0, frame="base_link")
    assert c.step().status == "refused: goal frame"


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    pytest.importorskip("onnxruntime")
    from expertnav.deploy.policies import load_policy

    return load_policy(sr.save_policy(sr.avoiding_actor(), tmp_path_factory.mktemp("avoid")))


def _drive(ctrl: Controller, clock: Clock, to_odom, max_steps: int = 300):
    """The simulator in expert_hall driven by ``ctrl`` (odometry poses from ``to_odom``): (outcome, poses)."""
    from expertnav.core.config import SimConfig
    from expertnav.core.sim import BatchSim
    from expertnav.core.worlds import load_world

    sim = BatchSim(load_world("expert_hall"), 1, SimConfig(lidar_noise=0.0))
    sim.reset(start=[START], goal=[GOAL])
    poses = []
    for _ in range(max_steps):
        ctrl.update_scan(**sr.scan_message_fields(sim.scan[0]))
        ctrl.update_odom(*to_odom(sim.pose[0]), frame="odom")
        out = ctrl.step()
        if out.goal_reached:
            return "goal", np.array(poses)
        assert out.status == "driving", (out.status, out.detail)
        res = sim.step(np.array([[out.v, out.w]]))
        clock.t += 0.1
        poses.append(res.pose[0].copy())
        if res.collision[0]:
            return "collision", np.array(poses)
    return "timeout", np.array(poses)


def _expert_hall_plan():
    from expertnav.core.planning import GlobalPlanner
    from expertnav.core.worlds import load_world, rasterize
    from expertnav.deploy.ros.mapplan import ROBOT_PLANNER

    grid = rasterize(load_world("expert_hall"))
    return grid, GlobalPlanner(grid, **ROBOT_PLANNER).plan(START, GOAL)


def test_a_path_through_a_doorway_is_driven_to_its_end(policy):
    """A plan round the corridor wall's corner and through the doorway, given as a path: the
    robot follows it (never 0.5 m off) and stops within 0.3 m of its end."""
    from expertnav.core.paths import closest_point

    _, path = _expert_hall_plan()
    assert path[:, 1].max() > 4.5 and abs(path[-1] - GOAL).max() < 1e-9  # it goes through the doorway
    clock = Clock()
    ctrl = Controller(policy, clock=clock)
    ctrl.set_path(path, frame="odom")
    outcome, poses = _drive(ctrl, clock, lambda p: p)
    assert outcome == "goal", poses[-1]
    assert math.hypot(*(poses[-1][:2] - GOAL)) < 0.3 + 0.1  # the last step's pose, 0.08 m before the stop
    assert max(closest_point(path, p).distance for p in poses) < 0.5


def test_map_planning_with_a_map_to_odom_offset_drives_to_the_goal(policy):
    """The node plans on the map itself; odometry is in a frame turned and moved from the map's
    (map_to_odom), and the goal is given in the map frame: it arrives at the goal on the map."""
    from expertnav.deploy.ros.mapplan import MapPlanning, MapToOdom

    grid, _ = _expert_hall_plan()
    off = MapToOdom(1.0, -0.5, 0.3)
    mp = MapPlanning(off, lookahead=1.0)
    mp.set_map(grid, frame="map")
    clock = Clock()
    ctrl = Controller(policy, clock=clock, map_planning=mp)
    ctrl.set_goal(*GOAL, frame="map")

    def to_odom(p):  # the inverse of the offset: the map pose in the odometry frame
        c, s = math.cos(off.yaw), math.sin(off.yaw)
        dx, dy = p[0] - off.x, p[1] - off.y
        return c * dx + s * dy, -s * dx + c * dy, p[2] - off.yaw

    outcome, poses = _drive(ctrl, clock, to_odom)
    assert outcome == "goal" and math.hypot(*(poses[-1][:2] - GOAL)) < 0.4, poses[-1]
    assert np.allclose(off.point_to_odom(off.pose_to_map([0.3, -1.2, 0.4])[:2]), [0.3, -1.2])


def test_a_new_map_is_planned_on_and_one_without_a_plan_keeps_the_old_plan():
    pytest.importorskip("skimage")
    from expertnav.core.worlds.grid import OccupancyGrid
    from expertnav.deploy.ros.mapplan import MapPlanning

    mp = MapPlanning()
    c, pol, _ = _fed(map_planning=mp)
    c.update_odom(0.5, 1.0, 0.0, frame="odom")
    data = np.zeros((40, 80), dtype=np.int8)  # 4 m x 2 m at 0.05 m, free
    mp.set_map(OccupancyGrid(data, 0.05), frame="map")
    c.set_goal(3.5, 1.0, frame="odom")
    assert c.step().status == "driving" and abs(pol.goals[-1][1] - 1.0) < 0.05
    first = c._route.follower
    box = data.copy()
    box[14:26, 30:40] = 100  # a box on the straight line: the new plan goes round it
    mp.set_map(OccupancyGrid(box, 0.05), frame="map")
    assert c.step().status == "driving" and c._route.follower is not first
    assert np.abs(c._route.follower.path[:, 1] - 1.0).max() > 0.5
    second = c._route.follower
    wall = data.copy()
    wall[:, 39:41] = 100  # the goal cut off: the plan on the previous map is kept
    mp.set_map(OccupancyGrid(wall, 0.05), frame="map")
    assert c.step().status == "driving" and c._route.follower is second
