"""Cleaning: a room driven leg by leg, collisions counted and recovered from, where a run stops."""

import numpy as np
import pytest

from expertnav.core.config import SimConfig
from expertnav.core.coverage import DEFAULT_EDGE_CLEARANCE
from expertnav.core.worlds import parse_world
from expertnav.core.controllers import pure_pursuit
from expertnav.experiments.cleaning import (BACK_OFF, LEG_MAX_COLLISIONS, PASS_BY, REJOIN_AHEAD, _back_off, clean,
                                            public)
from expertnav.experiments.routes import Controller, pure_pursuit_controller, world_planner

ROOM = parse_world({"name": "room", "size": [4.0, 3.0], "boundary": {"thickness": 0.2}})
HALL = parse_world({"name": "hall", "size": [6.0, 4.0], "boundary": {"thickness": 0.2}})
EDGE = 0.1 + DEFAULT_EDGE_CLEARANCE  #: the edge pass's y along the hall's bottom wall (x along its right: 6 - EDGE)


@pytest.fixture(scope="module")
def room():
    return world_planner(ROOM)


def test_pure_pursuit_cleans_a_small_room(room):
    """On the coverage plan's own edge passes, 5 cm beyond the collision distance, without lidar
    noise (its 1 cm standard deviation over a few beams takes that at times)."""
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
    back at a safe pose at least BACK_OFF m of driving earlier, and legs are skipped; the run goes
    through every leg and says nothing stopped it."""
    w, planner = room
    ram = Controller("ram", lambda obs, pose, target: np.tile([0.5, 0.0], (len(pose), 1)), True, 1.0)
    r = clean(ram, w, planner=planner, start=[1.0, 1.5, 0.0], progress=False)
    assert r["collisions"] >= 2 and r["collisions"] == len(r["collision_points"])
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


def swerving(boxes: list[tuple[float, float, float, float]], times: list[int]) -> Controller:
    """Pure pursuit, but in each of ``boxes`` (x0, x1, y0, y1, m; its first ``times`` visits) it
    turns right for up to 2 s, into the wall on its right; a back-off ends a turn."""
    left = dict(zip(boxes, times))
    state = {"turn": 0, "last": None}

    def command(obs, pose, target):
        x, y = pose[0, :2]
        if state["last"] is not None and np.hypot(x - state["last"][0], y - state["last"][1]) > 0.2:
            state["turn"] = 0  # backed off
        state["last"] = (x, y)
        for box, n in left.items():
            if not state["turn"] and n and box[0] < x < box[1] and box[2] < y < box[3]:
                left[box] -= 1
                state["turn"] = 20
        if state["turn"]:
            state["turn"] -= 1
            return np.array([[0.5, -1.0]])
        return pure_pursuit(pose, target)

    return Controller("swerving", command, True, 0.3)


def _at(x: float, y: float) -> tuple[float, float, float, float]:
    return (x - 0.1, x + 0.1, y - 0.15, y + 0.15)


@pytest.fixture(scope="module")
def hall():
    return world_planner(HALL)


@pytest.fixture(scope="module")
def hall_plain(hall):
    """The hall cleaned by plain pure pursuit (no collision), noise-free."""
    w, planner = hall
    return clean(swerving([], []), w, planner=planner, start=[1.0, 1.0, 0.0], progress=False,
                 sim_config=SimConfig(lidar_noise=0.0))


def _edge_hits(r) -> list:
    return [c for c in r["collision_points"] if c["kind"] == "edge"]


def test_collisions_at_two_places_of_an_edge_pass_cost_a_metre_each(hall, hall_plain):
    """Driving along the bottom wall (+x), the robot swerves into it at x = 2.5 and 4.8 m: each
    collision backs it off along the pass itself (an edge pass is safe) and the leg goes on 1 m
    ahead; the 20 m edge pass is not skipped, and the cleaning covers about as much as without them."""
    w, planner = hall
    r = clean(swerving([_at(2.5, EDGE), _at(4.8, EDGE)], [1, 1]), w, planner=planner, start=[1.0, 1.0, 0.0],
              progress=False, sim_config=SimConfig(lidar_noise=0.0))
    hits = _edge_hits(r)
    assert r["collisions"] == len(hits) == 2 and r["skipped_waypoints"] == 0 and r["stopped"] is None
    assert r["skipped_m"] == pytest.approx(2 * REJOIN_AHEAD)
    for c in hits:
        back = np.asarray(c["backed_off_to"])
        assert abs(back[1] - EDGE) < 0.1 and 0.3 < c["x"] - back[0] < 0.8  # back along the pass, not a lane
    assert hall_plain["collisions"] == 0 and r["coverage"] >= hall_plain["coverage"] - 0.03


def test_a_second_collision_at_one_place_passes_that_stretch_by(hall):
    w, planner = hall
    r = clean(swerving([_at(2.5, EDGE)], [2]), w, planner=planner, start=[1.0, 1.0, 0.0], progress=False,
              sim_config=SimConfig(lidar_noise=0.0))
    hits = _edge_hits(r)
    assert r["collisions"] == len(hits) == 2 and r["skipped_waypoints"] == 0
    assert hits[1]["x"] - hits[0]["x"] < 1.5
    assert r["skipped_m"] == pytest.approx(REJOIN_AHEAD + PASS_BY)


def test_a_leg_is_skipped_at_its_fifth_collision(hall):
    """The robot swerves into the wall wherever it is on the pass along the bottom and right walls."""
    w, planner = hall
    walls = [(1.5, 5.0, EDGE - 0.15, EDGE + 0.15), (5.85 - EDGE, 6.15 - EDGE, 0.8, 3.2)]
    r = clean(swerving(walls, [100, 100]), w, planner=planner, start=[1.0, 1.0, 0.0],
              progress=False, sim_config=SimConfig(lidar_noise=0.0))
    hits = _edge_hits(r)
    assert len(hits) == LEG_MAX_COLLISIONS and len({c["leg"] for c in hits}) == 1
    assert r["skipped_waypoints"] == 1 and r["skipped_m"] > (LEG_MAX_COLLISIONS - 1) * REJOIN_AHEAD


def test_back_off_goes_further_back_after_a_collision_right_after_one():
    driven = [0.0, 0.3, 0.6, 0.9, 1.2, 1.5]  # m driven to each pose; every pose but the last is safe
    safe = [0, 1, 2, 3, 4]
    assert _back_off(safe, driven) == 3  # the last one at least BACK_OFF (0.5 m) back
    # the robot backed off to pose 3 and collided 0.2 m later: 0.5 m further back than pose 3
    assert _back_off(safe, driven + [1.5, 1.7], before=driven[3] - BACK_OFF) == 1
    assert _back_off(safe, driven, before=-1.0) == 0 and _back_off([], driven) is None
