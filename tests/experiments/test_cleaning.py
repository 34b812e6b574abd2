"""Cleaning: a room driven leg by leg, collisions counted and recovered from, where a run stops."""

import numpy as np
import pytest

from expertnav.core.config import SimConfig
from expertnav.core.worlds import parse_world
from expertnav.experiments.cleaning import BACK_OFF, LEG_COLLISIONS, clean, public
from expertnav.experiments.routes import Controller, pure_pursuit_controller, world_planner

ROOM = parse_world({"name": "room", "size": [4.0, 3.0], "boundary": {"thickness": 0.2}})


@pytest.fixture(scope="module")
def room():
    return world_planner(ROOM)


def test_pure_pursuit_cleans_a_small_room(room):
    """Without lidar noise (the edge passes are 5 cm beyond the collision distance, and the
    noise's 1 cm standard deviation over a few beams takes that at times)."""
    w, planner = room
    r = clean(pure_pursuit_controller(lookahead=0.3), w, planner=planner, start=[1.0, 1.0, 0.0], progress=False,
              sim_config=SimConfig(lidar_noise=0.0))
    assert r["collisions"] == 0 and r["stopped"] is None and r["skipped_waypoints"] == 0
    assert r["coverage"] >= 0.85
    assert r["path_length_m"] == pytest.approx(r["planned_length_m"], rel=0.15)
    assert r["time_s"] > r["path_length_m"] / 0.5 * 0.9  # at most 0.5 m/s
    assert r["covered_m2"] <= r["floor_m2"] and set(r["legs"]) == {"edge", "lane", "link", "transit"}


def test_a_collision_is_counted_and_the_robot_backs_off(room):
    """A driver that rams straight ahead: every collision is counted, each time the robot is put
    back at a safe pose at least BACK_OFF m of driving earlier, and each leg is skipped after its
    second collision; the run goes through every leg and says nothing stopped it."""
    w, planner = room
    ram = Controller("ram", lambda obs, pose, target: np.tile([0.5, 0.0], (len(pose), 1)), True, 1.0)
    r = clean(ram, w, planner=planner, start=[1.0, 1.5, 0.0], progress=False)
    assert r["collisions"] >= LEG_COLLISIONS and r["collisions"] == len(r["collision_points"])
    assert r["stopped"] is None and r["skipped_waypoints"] >= 1
    poses = r["_poses"]
    hit = -1
    for c in r["collision_points"]:  # the same ram from the same pose hits the same place again: in order
        assert c["backed_off_to"] is not None
        hit += 1 + np.flatnonzero(np.hypot(poses[hit + 1:, 0] - c["x"], poses[hit + 1:, 1] - c["y"]) < 1e-12)[0]
        # the pose after the collision is the one backed off to, BACK_OFF m or more behind
        np.testing.assert_allclose(poses[hit + 1, :2], c["backed_off_to"])
        assert np.hypot(*(poses[hit, :2] - poses[hit + 1, :2])) >= BACK_OFF - 0.1
        assert planner.grid.lookup(planner.clearance, poses[hit + 1, None, :2], 0.0)[0] >= 0.35
    assert set(public(r)) >= {"coverage", "collisions", "time_s", "path_length_m", "skipped_waypoints", "stopped"}


def test_without_a_safe_pose_the_run_says_where_it_stopped(room):
    w, planner = room
    ram = Controller("ram", lambda obs, pose, target: np.tile([0.5, 0.0], (len(pose), 1)), True, 1.0)
    r = clean(ram, w, planner=planner, start=[3.55, 1.5, 0.0], progress=False)  # 0.35 m from the wall ahead
    assert r["collisions"] == 1 and r["collision_points"][0]["backed_off_to"] is None
    s = r["stopped"]
    assert s["reason"] == "a collision with no safe pose to back off to"
    assert s["x"] == pytest.approx(r["collision_points"][0]["x"]) and s["x"] > 3.5
