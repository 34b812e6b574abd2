"""Long routes: the drive of K routes in one batch, the three controllers, and the episode limit."""

import math

import numpy as np
import pytest

from expertnav.core.constants import DT
from expertnav.core.controllers import go_to_goal
from expertnav.core.worlds import parse_world
from expertnav.experiments.routes import (Route, controllers, drive_routes, plan_route, policy_controller,
                                          pure_pursuit_controller, route_steps, sample_routes, summarize,
                                          world_planner)

CORRIDOR = parse_world({"name": "corridor", "size": [12.0, 2.0], "boundary": {"thickness": 0.2}})
ELL = parse_world({"name": "ell", "size": [10.0, 10.0], "boundary": {"thickness": 0.2},
                   "obstacles": [{"type": "box", "center": [6.05, 6.05], "size": [7.9, 7.9]}]})  # an L 2 m wide


def test_the_episode_limit_is_three_times_the_path_at_half_a_metre_a_second():
    assert route_steps(10.0) == 600 and route_steps(10.01) == 601
    assert route_steps(1.0) == 100  # at least 10 s


def test_pure_pursuit_drives_an_empty_corridor_to_its_end():
    w, planner = world_planner(CORRIDOR)
    route = plan_route(planner, [1.0, 1.0, 0.0], [11.0, 1.0])
    assert route.length == pytest.approx(10.0, abs=0.05)
    row = drive_routes(pure_pursuit_controller(), w, [route], planner=planner, record=True)[0]
    assert row["end"] == "goal" and row["replans"] == 0
    # 9.7 m (to within 0.3 m of the goal) at 0.5 m/s, and a straight drive
    assert row["time_s"] == pytest.approx(9.7 / 0.5, abs=3 * DT)
    assert row["driven_length"] == pytest.approx(9.7, abs=0.1)
    assert np.abs(row["poses"][:, 1] - 1.0).max() < 0.01


def test_k_routes_in_one_batch_and_what_each_controller_is_handed():
    """Three routes round the L in one BatchSim; the planned controllers see goals at most their
    lookahead away, the bare one the final goal."""
    w, planner = world_planner(ELL)
    routes = [plan_route(planner, [9.0, 1.0, math.pi], [1.0, 9.0]),
              plan_route(planner, [1.0, 9.0, -math.pi / 2], [9.0, 1.0]),
              plan_route(planner, [5.0, 1.0, math.pi], [1.0, 5.0])]
    seen = {}

    def spy(name):
        def policy(obs):
            seen.setdefault(name, []).append(obs[:, 20].copy())
            return go_to_goal(obs)
        return policy

    planned = drive_routes(policy_controller(spy("planned")), w, routes, planner=planner)
    bare = drive_routes(policy_controller(spy("bare"), planned=False), w, routes, planner=planner)
    pp = drive_routes(pure_pursuit_controller(), w, routes, planner=planner)
    assert [r["end"] for r in pp] == ["goal"] * 3
    d_planned, d_bare = np.array(seen["planned"]), np.array(seen["bare"])
    assert d_planned.max() <= 2.5 + 0.05  # along the plan, from the closest point (a few cm off it)
    first = d_bare[0]
    np.testing.assert_allclose(first, [math.hypot(8, 8), math.hypot(8, 8), math.hypot(4, 4)], rtol=1e-5)
    # the go-to-goal driver given the final goal drives into the box, and so ends sooner
    assert bare[0]["end"] == "collision" and bare[0]["time_s"] < planned[0]["time_s"]
    s = summarize(pp)
    assert s["routes"] == 3 and s["success"] == 1.0 and s["collision"] == s["timeout"] == 0.0
    assert s["mean_planned_length"] == pytest.approx(np.mean([r.length for r in routes]))
    for r in pp:
        assert r["steps_limit"] == route_steps(r["planned_length"]) and r["time_s"] <= r["steps_limit"] * DT


def test_sampled_routes_are_long_and_reachable():
    w, planner = world_planner("expert_hall")
    routes = sample_routes(w, 5, seed=3, planner=planner)
    again = sample_routes(w, 5, seed=3, planner=planner)
    for r, q in zip(routes, again):
        np.testing.assert_array_equal(r.start, q.start)
        d = math.hypot(*(r.goal - r.start[:2]))
        assert 6.0 <= d <= 30.0 and r.length >= d - 1e-6
        np.testing.assert_allclose(r.path[0], r.start[:2]) and np.testing.assert_allclose(r.path[-1], r.goal)
        assert planner.grid.lookup(planner.clearance, np.stack([r.start[:2], r.goal]), 0.0).min() >= 0.6
    with pytest.raises(ValueError, match="no reachable start/goal pair"):
        sample_routes(CORRIDOR, 1, planner=world_planner(CORRIDOR)[1], distance=(20.0, 30.0), max_tries=5)
    assert [c.name for c in controllers(go_to_goal)] == ["policy+planner", "bare policy", "pure pursuit"]
    assert isinstance(routes[0], Route)


def test_rotate_above_turns_on_the_spot_to_a_target_behind_and_hands_the_rest_to_the_policy():
    policy = lambda obs: np.tile([0.0, 0.3], (len(obs), 1))  # noqa: E731  (v 0.5 m/s, w 0.3 rad/s)
    obs = np.zeros((3, 24), dtype=np.float32)
    obs[:, 21] = [2.0, -2.0, 0.5]  # theta: behind on the left, behind on the right, ahead
    pose, target = np.zeros((3, 3)), np.zeros((3, 2))
    vw = policy_controller(policy, rotate_above=math.pi / 2).command(obs, pose, target)
    np.testing.assert_allclose(vw, [[0.0, 1.0], [0.0, -1.0], [0.5, 0.3]])
    plain = policy_controller(policy).command(obs, pose, target)
    np.testing.assert_allclose(plain, [[0.5, 0.3]] * 3)
