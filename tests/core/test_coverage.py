"""Coverage accounting and the boustrophedon cleaning path, on rooms whose answers are known."""

import math

import numpy as np
import pytest

from expertnav.core.coverage import (CoverageMap, boustrophedon_cells, ideal_poses, legs_waypoints, plan_coverage,
                                     reachable_floor)
from expertnav.core.planning import GlobalPlanner, PlanningError
from expertnav.core.worlds import parse_world, rasterize

RES = 0.05


def _room(size=(8.0, 6.0), obstacles=()):
    return parse_world({"name": "room", "size": list(size), "boundary": {"thickness": 0.2},
                        "obstacles": list(obstacles)})


def test_a_lane_covers_exactly_the_cells_under_its_footprint():
    """A robot driven from x = 1 to x = 3 along y = 2 at 0.1 m a step, heading +x, with a 0.5 m
    footprint: the cells whose centres lie in [1, 3] x [1.75, 2.25], no other."""
    grid = rasterize(_room(), RES)
    cm = CoverageMap(grid, 0.5)
    xs = np.linspace(1.0, 3.0, 21)
    cm.sweep_poses(np.stack([xs, np.full_like(xs, 2.0), np.zeros_like(xs)], axis=1))
    rows, cols = np.nonzero(cm.covered)
    centres = grid.cell_to_world(np.stack([rows, cols], axis=1))
    assert len(rows) == 40 * 10  # 2 m x 0.5 m of 0.05 m cells
    assert centres[:, 0].min() == pytest.approx(1.025) and centres[:, 0].max() == pytest.approx(2.975)
    assert centres[:, 1].min() == pytest.approx(1.775) and centres[:, 1].max() == pytest.approx(2.225)
    assert cm.sweep((3.0, 2.0, 0.0), (3.0, 2.0, 0.0)) == 0  # standing still sweeps nothing
    # the same lane along y, heading +y: the footprint lies across x now
    cm2 = CoverageMap(grid, 0.5)
    cm2.sweep((4.0, 1.0, math.pi / 2), (4.0, 3.0, math.pi / 2))
    c = grid.cell_to_world(np.argwhere(cm2.covered))
    assert len(c) == 400 and c[:, 0].min() == pytest.approx(3.775) and c[:, 1].max() == pytest.approx(2.975)


def test_turning_on_the_spot_sweeps_about_the_footprint_disc():
    grid = rasterize(_room(), RES)
    cm = CoverageMap(grid, 0.5)
    yaw = np.linspace(0.0, math.pi, 33)
    cm.sweep_poses(np.stack([np.full_like(yaw, 4.0), np.full_like(yaw, 3.0), yaw], axis=1))
    area = cm.covered.sum() * RES ** 2
    assert area == pytest.approx(math.pi * 0.25 ** 2, rel=0.1)  # a half turn of the segment: the whole disc
    c = grid.cell_to_world(np.argwhere(cm.covered))
    assert np.hypot(c[:, 0] - 4.0, c[:, 1] - 3.0).max() <= 0.25


def test_decomposition_around_a_pillar():
    """An open square with a hole in the middle splits into four cells: below, left, right, above."""
    m = np.ones((30, 30), dtype=bool)
    m[10:20, 12:18] = False
    cells = boustrophedon_cells(m)
    assert len(cells) == 4
    rows = sorted((c[0][0], c[-1][0], c[0][1], c[0][2]) for c in cells)
    assert rows == [(0, 9, 0, 29), (10, 19, 0, 11), (10, 19, 18, 29), (20, 29, 0, 29)]
    assert sum(hi - lo + 1 for c in cells for _, lo, hi in c) == m.sum()


def test_reachable_floor_leaves_out_a_closed_room():
    world = _room(obstacles=[{"type": "wall", "from": [5.0, 0.0], "to": [5.0, 6.0]}])
    planner = GlobalPlanner(rasterize(world, RES), radius=0.3, margin=0.2)
    centres, floor = reachable_floor(planner, [2.0, 3.0], 0.5)
    pts = planner.grid.cell_to_world(np.argwhere(floor))
    assert pts[:, 0].max() < 5.0 and pts[:, 0].min() > 0.1
    # every floor cell within 0.25 m of a centre, none of them closer than 0.05 m to a wall
    assert planner.clearance[floor].min() >= 0.3 - 0.25 - RES
    with pytest.raises(PlanningError, match="clear of the obstacles"):
        reachable_floor(planner, [0.2, 3.0], 0.5)


def test_an_empty_rooms_lanes_cover_it_in_the_kinematic_ideal():
    """Driven exactly (turning on the spot at every bend), the cleaning path of an empty 8 m x 6 m
    room covers >= 95% of its reachable floor; its lanes are parallel to x, at most the width
    apart, and every leg keeps the collision distance from the walls."""
    planner = GlobalPlanner(rasterize(_room(), RES), radius=0.3, margin=0.2, clearance_weight=1.0)
    plan = plan_coverage(planner, [1.0, 1.0, 0.0], width=0.5)
    lanes = [leg.path for leg in plan.legs if leg.kind == "lane"]
    ys = sorted({round(float(p[0, 1]), 3) for p in lanes})
    assert all(np.allclose(p[:, 1], p[0, 1]) for p in lanes)
    assert max(np.diff(ys)) <= 0.5 + 1e-9 and ys[0] == pytest.approx(0.6 + 0.1, abs=RES)
    assert {leg.kind for leg in plan.legs} <= {"lane", "link", "edge", "transit"}
    path = plan.path()
    assert planner.grid.lookup(planner.clearance, path, outside=0.0).min() >= 0.3
    cm = CoverageMap(planner.grid, 0.5, plan.floor)
    cm.sweep_poses(ideal_poses(path))
    assert cm.fraction() >= 0.95
    # and without the edge passes, the lanes alone leave the strip along the walls
    bare = plan_coverage(planner, [1.0, 1.0, 0.0], width=0.5, edges=False)
    cm_bare = CoverageMap(planner.grid, 0.5, bare.floor)
    cm_bare.sweep_poses(ideal_poses(bare.path()))
    assert 0.6 < cm_bare.fraction() < cm.fraction()
    assert len(legs_waypoints(plan.legs)) == len(plan.legs)


def test_an_overlap_brings_the_lanes_closer_and_is_checked():
    planner = GlobalPlanner(rasterize(_room(), RES), radius=0.3, margin=0.2, clearance_weight=1.0)

    def lane_rows(plan):
        return np.array(sorted({round(float(leg.path[0, 1]), 3) for leg in plan.legs if leg.kind == "lane"}))

    plain = lane_rows(plan_coverage(planner, [1.0, 1.0, 0.0], width=0.5))
    closer = lane_rows(plan_coverage(planner, [1.0, 1.0, 0.0], width=0.5, overlap=0.1))
    assert np.diff(closer)[:-1] == pytest.approx(0.4) and np.diff(plain)[:-1] == pytest.approx(0.5)
    assert len(closer) > len(plain) and closer[0] == plain[0]
    for bad in (-0.1, 0.5):
        with pytest.raises(ValueError, match="overlap"):
            plan_coverage(planner, [1.0, 1.0, 0.0], width=0.5, overlap=bad)


def test_ideal_poses_turn_on_the_spot():
    p = ideal_poses(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]), step=0.5, turn_step=0.5)
    np.testing.assert_allclose(p[:3, :2], [[0, 0], [0.5, 0], [1, 0]])
    turn = p[(p[:, 0] == 1.0) & (p[:, 1] == 0.0)]
    assert turn[0, 2] == 0.0 and turn[-1, 2] == pytest.approx(math.pi / 2) and len(turn) == 5
    np.testing.assert_allclose(p[-1], [1.0, 1.0, math.pi / 2])
