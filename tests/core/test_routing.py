"""Following a plan: the waypoint handed along an L path, and the three replanning rules."""

import math

import numpy as np
import pytest

from expertnav.core.constants import MAX_RANGE
from expertnav.core.planning import GlobalPlanner, resample_path
from expertnav.core.routing import FollowRules, RouteFollower
from expertnav.core.worlds import parse_world, rasterize
from expertnav.core.worlds.grid import BEAM_ANGLES

ROOM = parse_world({"name": "room", "size": [10.0, 10.0], "boundary": {"thickness": 0.2}})


@pytest.fixture(scope="module")
def planner():
    return GlobalPlanner(rasterize(ROOM), radius=0.3, margin=0.2)


def _l_path():
    return resample_path(np.array([[1.0, 1.0], [6.0, 1.0], [6.0, 6.0]]), 0.25)


def test_waypoints_along_an_l_path(planner):
    """Each pose along the L gets the point 2 m further along the path; round the corner the
    waypoint is on the second leg; it never passes the end; a robot on the path never replans."""
    f = RouteFollower(planner, [6.0, 6.0], FollowRules(lookahead=2.0), path=_l_path())
    want = [((1.0, 1.0, 0.0), (3.0, 1.0)),
            ((3.0, 1.0, 0.0), (5.0, 1.0)),
            ((5.0, 1.0, 0.0), (6.0, 2.0)),          # 1 m to the corner, 1 m up the second leg
            ((6.0, 1.5, math.pi / 2), (6.0, 3.5)),
            ((6.0, 4.5, math.pi / 2), (6.0, 6.0)),  # clipped at the final goal
            ((6.0, 5.9, math.pi / 2), (6.0, 6.0))]
    for pose, goal in want:
        np.testing.assert_allclose(f.update(pose), goal, atol=1e-9)
    assert f.replans == 0 and f.failures == 0
    assert f.s == pytest.approx(9.9)


def test_the_closest_point_never_jumps_back_nor_through_a_wall(planner):
    """A U path whose two legs pass 1 m apart: the robot on the first leg gets its waypoint on the
    first leg, though the second leg's start is nearer than the point it came from."""
    path = resample_path(np.array([[1.0, 2.0], [8.0, 2.0], [8.0, 3.0], [1.0, 3.0]]), 0.25)
    f = RouteFollower(planner, [1.0, 3.0], FollowRules(lookahead=1.0, stray=5.0), path=path)
    for x in (1.0, 2.0, 3.0, 4.0):
        wp = f.update((x, 2.45, 0.0))  # 0.45 m off the first leg, 0.55 m off the second
        assert wp[1] == pytest.approx(2.0) and wp[0] == pytest.approx(x + 1.0)
    wp = f.update((3.0, 2.6, 0.0))  # nearer the second leg now, but its part there is 10 m on
    assert wp[1] == pytest.approx(2.0)


def test_a_robot_that_strays_replans_from_where_it_is(planner):
    f = RouteFollower(planner, [6.0, 6.0], FollowRules(lookahead=2.0, stray=1.0), path=_l_path())
    f.update((2.0, 1.0, 0.0))
    wp = f.update((2.0, 2.5, 0.0))  # 1.5 m off the path
    assert f.replans == 1 and f.reasons == {"strayed": 1}
    np.testing.assert_allclose(f.path[0], [2.0, 2.5])
    np.testing.assert_allclose(f.path[-1], [6.0, 6.0])
    assert np.hypot(*(wp - [2.0, 2.5])) == pytest.approx(2.0, abs=0.05)


def _scan_with_box(pose, centre, half):
    """180 ranges from ``pose`` that hit a square of half-size ``half`` at ``centre`` (else none)."""
    r = np.full(len(BEAM_ANGLES), MAX_RANGE)
    x, y, yaw = pose
    for i, a in enumerate(BEAM_ANGLES):
        d = np.array([math.cos(yaw + a), math.sin(yaw + a)])
        for t in np.arange(0.0, MAX_RANGE, 0.01):
            p = np.array([x, y]) + t * d
            if np.all(np.abs(p - centre) <= half):
                r[i] = t
                break
    return r


def test_a_mover_on_the_path_ahead_replans_around_it(planner):
    """The lidar sees a box the map does not have, on the path 2 m ahead: the follower replans,
    and the new path keeps the planner's radius from every return it saw."""
    path = resample_path(np.array([[1.0, 5.0], [9.0, 5.0]]), 0.25)
    f = RouteFollower(planner, [9.0, 5.0], FollowRules(), path=path)
    pose = (1.0, 5.0, 0.0)
    scan = _scan_with_box(pose, np.array([3.5, 5.0]), 0.25)
    f.update(pose, scan)
    assert f.reasons == {"blocked": 1}
    hits = np.flatnonzero(scan < MAX_RANGE)
    pts = np.stack([1.0 + scan[hits] * np.cos(BEAM_ANGLES[hits]), 5.0 + scan[hits] * np.sin(BEAM_ANGLES[hits])], 1)
    d = np.hypot(f.path[:, None, 0] - pts[None, :, 0], f.path[:, None, 1] - pts[None, :, 1])
    assert d.min() >= 0.3 - 0.05  # the planner's radius, less a cell
    # the same returns again do not replan again; the walls (in the map) never do
    f.update(pose, scan)
    assert f.replans == 1
    g = RouteFollower(planner, [9.0, 5.0], FollowRules(), path=path[path[:, 0] >= 8.0])
    g.update((8.0, 5.0, 0.0), _scan_with_box((8.0, 5.0, 0.0), np.array([10.0, 5.0]), 0.1))  # the wall at x = 9.9
    assert g.replans == 0


def test_no_progress_replans_after_patience(planner):
    f = RouteFollower(planner, [6.0, 6.0], FollowRules(patience=20), path=_l_path())
    for _ in range(19):
        f.update((1.0, 1.0, 0.0))
    assert f.replans == 0
    f.update((1.0, 1.0, 0.0))
    assert f.reasons == {"no_progress": 1}


def test_a_leg_follower_rejoins_its_path_and_a_loop_is_done_only_once_driven(planner):
    loop = resample_path(np.array([[2.0, 2.0], [7.0, 2.0], [7.0, 7.0], [2.0, 7.0], [2.0, 2.0]]), 0.25)
    f = RouteFollower(planner, loop[-1], FollowRules(lookahead=1.0), path=loop, rejoin=1.0)
    assert not f.done((2.0, 2.0, 0.0), 0.3)  # at its end, but nothing driven
    f.update((4.0, 2.0, 0.0))
    f.update((4.0, 3.5, 0.0))  # strays: back to the loop 1 m ahead, not straight to its end
    assert f.reasons == {"strayed": 1}
    assert f.length > 15.0 and np.allclose(f.path[-1], [2.0, 2.0])
    assert np.hypot(*(f.path - [5.0, 2.0]).T).min() < 0.2
    for p in resample_path(np.array([[5.0, 2.0], [7.0, 2.0], [7.0, 7.0], [2.0, 7.0], [2.0, 2.1]]), 0.5):
        f.update((*p, 0.0))
    assert f.replans == 1 and f.done((2.0, 2.1, 0.0), 0.3)


def test_a_replan_can_rejoin_further_ahead_than_the_followers_own_rule(planner):
    line = resample_path(np.array([[2.0, 2.0], [8.0, 2.0]]), 0.25)
    f = RouteFollower(planner, line[-1], FollowRules(lookahead=1.0), path=line, rejoin=1.0)
    f.update((4.0, 2.0, 0.0))  # 2 m along
    assert f.replan((4.0, 2.5, 0.0), rejoin=3.0)  # back to the line at x = 7, not 5
    near = np.hypot(*(f.path - [5.0, 2.0]).T).min()
    assert near > 0.2 and np.hypot(*(f.path - [7.0, 2.0]).T).min() < 0.2 and f.rejoin == 1.0


def test_the_waypoint_in_sight_is_not_handed_round_a_corner():
    """An L corridor 2 m wide round a block: 1.4 m before the corner the point 4 m along the plan
    is behind the block's corner; in sight, the waypoint is pulled back to where the line to it
    keeps clear."""
    world = parse_world({"name": "ell", "size": [10.0, 10.0], "boundary": {"thickness": 0.2},
                         "obstacles": [{"type": "box", "center": [6.05, 6.05], "size": [7.9, 7.9]}]})
    planner = GlobalPlanner(rasterize(world), radius=0.3, margin=0.2)
    path = np.array([[3.5, 1.1], [1.1, 1.1], [1.1, 9.0]])
    pose = (2.5, 1.1, math.pi)
    blind = RouteFollower(planner, path[-1], FollowRules(lookahead=4.0, in_sight=False), path=path)
    np.testing.assert_allclose(blind.update(pose), [1.1, 3.7], atol=1e-9)  # 1.4 m on, 2.6 m up
    seeing = RouteFollower(planner, path[-1], FollowRules(lookahead=4.0), path=path)
    wp = seeing.update(pose)
    assert wp[0] == pytest.approx(1.1) and 1.1 < wp[1] < 3.0  # round the corner, but less far
    # the line from the robot to it keeps the plan's clearance (here: the robot's own, 1 m)
    xs = np.linspace(0.0, 1.0, 50)[:, None] * (wp - pose[:2]) + pose[:2]
    assert planner.grid.lookup(planner.clearance, xs, 0.0).min() >= 0.5 - 0.05
    # in the open, the waypoint is the plain one
    long = np.array([[9.0, 1.1], [1.1, 1.1], [1.1, 9.0]])
    seeing = RouteFollower(planner, path[-1], FollowRules(lookahead=2.5), path=long)
    np.testing.assert_allclose(seeing.update((8.0, 1.1, math.pi)), [5.5, 1.1], atol=1e-9)
