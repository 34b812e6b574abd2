"""The global planner on small worlds whose answers are known, and the waypoint rule."""

import math

import numpy as np
import pytest

from expertnav.core.constants import ROBOT_RADIUS
from expertnav.core.geometry import clearance, obstacles_to_primitives
from expertnav.core.planning import (DEFAULT_MARGIN, GlobalPlanner, PlanningError, arc_lengths, closest_point,
                                     lookahead_point, plan_path, strayed)
from expertnav.core.worlds import parse_world, rasterize

RES = 0.05


def _world(obstacles, size=(8.0, 6.0)):
    return parse_world({"name": "t", "size": list(size), "boundary": {"thickness": 0.2}, "obstacles": obstacles})


GAP = _world([{"type": "wall", "from": [4, 0], "to": [4, 2.5]}, {"type": "wall", "from": [4, 3.5], "to": [4, 6]}])


def test_a_wall_with_one_gap():
    grid = rasterize(GAP, RES)
    path = plan_path(grid, [1.0, 1.0], [7.0, 1.0])
    assert np.allclose(path[0], [1, 1]) and np.allclose(path[-1], [7, 1])
    assert np.all(np.hypot(*np.diff(path, axis=0).T) <= 0.25 + 1e-9)  # waypoints at most 0.25 m apart
    # it crosses x = 4 once, through the gap y in [2.5, 3.5], with the inflated clearance kept
    i = np.flatnonzero(np.diff(np.sign(path[:, 0] - 4.0)))
    assert len(i) == 1
    a, b = path[i[0]], path[i[0] + 1]
    y_cross = a[1] + (4.0 - a[0]) * (b[1] - a[1]) / (b[0] - a[0])
    r = ROBOT_RADIUS + DEFAULT_MARGIN
    assert 2.5 + r - RES <= y_cross <= 3.5 - r + RES
    dense = np.concatenate([np.linspace(p, q, 20) for p, q in zip(path[:-1], path[1:])])
    # the exact geometry's clearance everywhere along it: the inflation less a cell (the cells'
    # clearance is measured at their centres, and the simplified path may cut half a cell)
    assert clearance(dense, obstacles_to_primitives(GAP.obstacles)).min() >= ROBOT_RADIUS + DEFAULT_MARGIN - RES
    # and it is the shortest such path within 1.5%: round the wall end's corners (3.925, 2.5) and
    # (4.075, 2.5) at r, a tangent from each end, an arc over each corner and the step between them
    d = np.array([3.925, 2.5]) - [1.0, 1.0]
    dist = math.hypot(*d)
    arc = math.atan2(d[1], d[0]) + math.asin(r / dist)  # the tangent's heading = the arc up to the top
    ideal = 2 * (math.sqrt(dist ** 2 - r ** 2) + r * arc) + 0.15
    assert abs(arc_lengths(path)[-1] - ideal) <= 0.015 * ideal


def test_a_straight_corridor_is_a_straight_path_of_known_length():
    world = _world([], size=(10.0, 2.0))
    path = plan_path(rasterize(world, RES), [1.0, 1.0], [9.0, 1.0])
    assert abs(arc_lengths(path)[-1] - 8.0) <= RES and np.abs(path[:, 1] - 1.0).max() <= RES
    assert len(path) == 33  # 8 m in 32 steps of at most 0.25 m


def test_clearance_weight_keeps_away_from_a_pillar():
    world = _world([{"type": "circle", "center": [4.0, 3.0], "radius": 0.5}])
    grid = rasterize(world, RES)
    prims = obstacles_to_primitives(world.obstacles)
    plain = plan_path(grid, [1.0, 3.1], [7.0, 3.1])
    kept = plan_path(grid, [1.0, 3.1], [7.0, 3.1], clearance_weight=3.0, clearance_reach=1.0)
    c_plain, c_kept = clearance(plain, prims).min(), clearance(kept, prims).min()
    assert c_plain < ROBOT_RADIUS + DEFAULT_MARGIN + 2 * RES and c_kept > c_plain + 0.3
    assert arc_lengths(kept)[-1] > arc_lengths(plain)[-1]


_CORNERS = [[4.5, 1.5], [7.5, 1.5], [7.5, 4.5], [4.5, 4.5]]
ROOM = [{"type": "wall", "from": a, "to": b, "thickness": 0.1} for a, b in zip(_CORNERS, _CORNERS[1:] + _CORNERS[:1])]


def test_unplannable_ends_name_which():
    planner = GlobalPlanner(rasterize(_world(ROOM), RES))
    with pytest.raises(PlanningError, match=r"goal \(6, 3\) cannot be reached from start \(1, 1\)"):
        planner.plan([1.0, 1.0, 0.0], [6.0, 3.0])
    with pytest.raises(PlanningError, match=r"start \(6, 3\) is in an obstacle"):
        plan_path(rasterize(_world(ROOM + [{"type": "box", "center": [6.0, 3.0], "size": [1.0, 1.0]}]), RES),
                  [6.0, 3.0], [1.0, 1.0])
    with pytest.raises(PlanningError, match=r"goal \(4.3, 3\) is 0.1\d m from an obstacle, closer than the robot"):
        planner.plan([1.0, 1.0], [4.3, 3.0])
    with pytest.raises(PlanningError, match=r"goal \(9, 1\) is outside the map \[0, 8\] x \[0, 6\]"):
        planner.plan([1.0, 1.0], [9.0, 1.0])
    # a start near a wall (inside the margin, outside the radius) still plans: it leaves the wall first
    path = planner.plan([4.45 - ROBOT_RADIUS - 0.05, 3.0], [1.0, 1.0])
    assert np.allclose(path[-1], [1, 1])


def test_a_narrow_passage_is_used_when_nothing_else_connects():
    # a door 0.6 m wide: wider than the robot (0.5 m) but not than robot + margins (0.7 m)
    world = _world([{"type": "wall", "from": [4, 0], "to": [4, 2.7], "thickness": 0.1},
                    {"type": "wall", "from": [4, 3.3], "to": [4, 6], "thickness": 0.1}])
    path = plan_path(rasterize(world, RES), [1.0, 3.0], [7.0, 3.0])
    assert np.abs(path[:, 1] - 3.0).max() < 2 * RES
    with pytest.raises(PlanningError, match="cannot be reached"):
        plan_path(rasterize(world, RES), [1.0, 3.0], [7.0, 3.0], radius=0.32)


def test_replans_on_one_planner_match_fresh_planners():
    # the planner keeps one search object; each plan resets it, an unreachable goal included
    grid = rasterize(_world(ROOM + [{"type": "circle", "center": [2.0, 4.0], "radius": 0.4}]), RES)
    planner = GlobalPlanner(grid)
    pairs = [([1.0, 1.0], [7.5, 5.5]), ([1.0, 5.0], [3.0, 1.0]), ([7.5, 0.5], [0.5, 5.5])]
    for start, goal in pairs + pairs[::-1]:
        assert np.array_equal(planner.plan(start, goal), GlobalPlanner(grid).plan(start, goal))
        with pytest.raises(PlanningError, match="cannot be reached"):
            planner.plan(start, [6.0, 3.0])  # inside the closed room


L_PATH = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [4.0, 0.0], [4.0, 1.0], [4.0, 2.0], [4.0, 4.0]])


def test_lookahead_on_an_l_shaped_path():
    # closest point (3, 0), 3 m along; 2 m further is round the corner, 1 m up the second leg
    assert np.allclose(lookahead_point(L_PATH, [3.0, 0.2, 1.0], lookahead=2.0), [4.0, 1.0])
    # near the corner, from either leg
    assert np.allclose(lookahead_point(L_PATH, [3.9, -0.3], lookahead=2.5), [4.0, 2.4])
    assert np.allclose(lookahead_point(L_PATH, [4.2, 0.5], lookahead=2.5), [4.0, 3.0])
    # never past the final goal
    assert np.allclose(lookahead_point(L_PATH, [4.1, 3.0], lookahead=2.5), [4.0, 4.0])
    assert np.allclose(lookahead_point(L_PATH, [6.0, 6.0], lookahead=2.5), [4.0, 4.0])
    # off the path: the robot's closest point, not its position, is where the lookahead starts
    near = closest_point(L_PATH, [2.0, 1.5])
    assert math.isclose(near.s, 2.0) and np.allclose(near.point, [2, 0]) and math.isclose(near.distance, 1.5)
    assert not strayed(L_PATH, [2.0, 0.9], threshold=1.0) and strayed(L_PATH, [2.0, 1.5], threshold=1.0)


def test_progress_keeps_a_robot_from_jumping_back_on_a_path_that_returns():
    u_turn = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 1.0], [0.0, 1.0]])
    pose = [1.0, 0.45]  # nearer the first leg (0.45) than the last (0.55)
    assert math.isclose(closest_point(u_turn, pose).s, 1.0)
    # having got 6 m along already, the robot is on the last leg
    p = closest_point(u_turn, pose, s_min=6.0)
    assert math.isclose(p.s, 8.0) and np.allclose(p.point, [1.0, 1.0])
    assert np.allclose(lookahead_point(u_turn, pose, lookahead=0.5, s_min=6.0), [0.5, 1.0])
