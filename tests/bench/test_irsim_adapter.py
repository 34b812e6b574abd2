"""The IR-SIM side of `expertnav bench sim`: same scene, 180-beam lidar that reads true distances."""

import math

import numpy as np
import pytest

pytest.importorskip("irsim")

from expertnav.bench.irsim_adapter import (  # noqa: E402
    LIDAR_ANGLE_RANGE, irsim_config, make_irsim_env, measure_irsim, scene_layout)
from expertnav.core.constants import BEAM_ANGLES_DEG, MAX_RANGE, N_BEAMS  # noqa: E402
from expertnav.core.worlds import load_world, parse_world  # noqa: E402

# Robot at (2, 5) facing +x in a walled 10 m x 10 m room (walls 0.2 m thick on the edges, so their
# inner faces are at 0.1 and 9.9). Ahead: a box whose near face is 3 m away; left: a circle whose
# near side is 2.5 m away; right: a bare segment 3 m away.
START = (2.0, 5.0, 0.0)
ROOM = {
    "name": "bench_room",
    "size": [10.0, 10.0],
    "boundary": {"thickness": 0.2},
    "obstacles": [
        {"type": "box", "center": [5.25, 5.0], "size": [0.5, 0.5]},
        {"type": "circle", "center": [2.0, 8.0], "radius": 0.5},
        {"type": "segment", "from": [0.5, 2.0], "to": [3.5, 2.0]},
        {"type": "polygon", "points": [[7.0, 7.0], [8.0, 7.0], [8.0, 7.5], [7.5, 7.5], [7.5, 8.5], [7.0, 8.5]]},
        {"type": "wall", "from": [6.0, 1.0], "to": [9.0, 1.0], "thickness": 0.15},
    ],
}


@pytest.fixture()
def room():
    return parse_world(ROOM)


@pytest.fixture()
def scene(room):
    s = make_irsim_env(room, start=START)
    yield s
    s.close()


def _beam_near(scene, deg):
    return int(np.argmin(np.abs(scene.beam_angles() - math.radians(deg))))


def test_lidar_has_180_finite_beams_on_our_beam_centres(scene):
    ranges = scene.ranges()
    assert ranges.shape == (N_BEAMS,)
    assert np.all(np.isfinite(ranges))
    assert np.all((ranges > 0) & (ranges <= MAX_RANGE))
    np.testing.assert_allclose(np.degrees(scene.beam_angles()), BEAM_ANGLES_DEG, atol=1e-9)
    assert scene.robot.lidar.range_max == MAX_RANGE
    assert LIDAR_ANGLE_RANGE == pytest.approx(math.radians(179.0))


def test_beams_read_the_distance_of_known_obstacles(scene):
    r = scene.ranges()
    # the two beams at -0.5 and +0.5 deg hit the box face x = 5.0: 3 / cos(0.5 deg)
    for deg in (-0.5, 0.5):
        assert r[_beam_near(scene, deg)] == pytest.approx(3.0 / math.cos(math.radians(0.5)), abs=1e-3)
    # +89.5 deg (left): the circle centred 3 m away with radius 0.5
    assert r[_beam_near(scene, 89.5)] == pytest.approx(2.5, abs=0.01)
    # -89.5 deg (right): the segment y = 2, 3 m away
    assert r[_beam_near(scene, -89.5)] == pytest.approx(3.0 / math.cos(math.radians(0.5)), abs=1e-3)
    # a beam that misses everything but the walls ends on the inner face of the east wall
    k = _beam_near(scene, -10.5)
    x_hit = START[0] + r[k] * math.cos(math.radians(-10.5))
    assert x_hit == pytest.approx(9.9, abs=1e-3)


def test_scene_holds_every_obstacle_with_its_irsim_shape(room):
    layout = scene_layout(room, start=START)
    cfg = irsim_config(room, layout.starts[0], layout.movers)
    names = [o["shape"]["name"] for o in cfg["obstacle"]]
    # 4 boundary walls, box, circle, segment, polygon, thick wall
    assert names == ["polygon"] * 4 + ["rectangle", "circle", "linestring", "polygon", "polygon"]
    lidar = cfg["robot"][0]["sensors"][0]
    assert (lidar["name"], lidar["number"], lidar["range_max"]) == ("lidar2d", N_BEAMS, MAX_RANGE)
    assert cfg["robot"][0]["kinematics"]["name"] == "diff"
    assert cfg["robot"][0]["shape"] == {"name": "circle", "radius": 0.25}


def test_movers_are_placed_free_and_fixed():
    world = parse_world({**ROOM, "movers": [{"type": "box", "size": [0.5, 0.5], "count": 4}]})
    a, b = scene_layout(world, seed=3), scene_layout(world, seed=3)
    assert a == b and len(a.movers) == 4
    from shapely.geometry import Point, Polygon

    statics = [Polygon(o.polygon()) if o.polygon() else None for o in world.obstacles]
    for m in a.movers:
        box = Polygon(m.polygon())
        assert all(s is None or not box.intersects(s) for s in statics)
        for x, y, _ in a.starts:
            assert box.distance(Point(x, y)) > 0.25
    s = make_irsim_env(world, seed=3)
    try:
        assert len(s.env.obstacle_list) == len(world.obstacles) + 4
    finally:
        s.close()


def test_scan_changes_as_the_robot_drives(scene):
    before = scene.ranges().copy()
    pose0 = scene.robot.state[:3, 0].copy()
    scene.env.step(np.array([[0.5], [0.2]]))
    pose1 = scene.robot.state[:3, 0]
    assert pose1[0] - pose0[0] == pytest.approx(0.05, abs=1e-3)  # v * dt
    assert pose1[2] - pose0[2] == pytest.approx(0.02, abs=1e-6)  # w * dt
    after = scene.ranges()
    assert after.shape == (N_BEAMS,) and not np.array_equal(before, after)


def test_measurement_continues_through_collisions(room):
    # drive straight into the box 3 m ahead: a collision after ~26 steps, then a reset
    scene = make_irsim_env(room, start=START)
    try:
        res = measure_irsim(room, seconds=None, steps=120, command=(1.0, 0.0), warmup_steps=0, scene=scene)
    finally:
        scene.close()
    assert res["steps"] == 120 and res["beams"] == N_BEAMS
    assert res["resets"] >= 3
    assert res["scan_changes"] > 100
    assert res["steps_per_s"] > 0


def test_training_arena_builds():
    world = load_world("training_arena")
    s = make_irsim_env(world)
    try:
        r = s.ranges()
        assert r.shape == (N_BEAMS,) and np.all(np.isfinite(r)) and r.max() <= MAX_RANGE
        assert len(s.env.obstacle_list) == len(world.obstacles) + sum(m.count for m in world.movers)
    finally:
        s.close()


def test_a_map_world_is_irsims_obstacle_map():
    """A 4 m x 3 m map at 0.05 m with its corner at (-2, -1) and walls 2 cells thick: IR-SIM (the
    map as its obstacle image, offset to the origin) and our simulator read the wall ahead of a
    robot at (0, 0.5) facing +x, 1.9 m away, to within two cells."""
    from expertnav.bench.sim import building_map_world
    from expertnav.core.sim import BatchSim
    from expertnav.core.worlds import OccupancyGrid, World

    data = np.zeros((60, 80), np.int8)
    data[:2], data[-2:], data[:, :2], data[:, -2:] = 100, 100, 100, 100
    grid = OccupancyGrid(data, 0.05, (-2.0, -1.0, 0.0))
    world = World(name="site", size=(4.0, 3.0), obstacles=(), origin=(-2.0, -1.0), grid=grid)
    s = make_irsim_env(world, start=(0.0, 0.5, 0.0))
    try:
        assert s.config["world"]["offset"] == [-2.0, -1.0] and s.config["world"]["obstacle_map"].endswith(".png")
        ahead = s.ranges()[88:92].min()
    finally:
        s.close()
    sim = BatchSim(world, 1)
    sim.reset(start=[[0.0, 0.5, 0.0]], goal=[[1.0, 0.5]])
    assert abs(ahead - 1.9) <= 0.1 and abs(sim.scan[0, 88:92].min() - 1.9) <= 0.1
    floor = building_map_world(size=(20.0, 15.0))
    assert floor.obstacles == () and floor.grid.shape == (300, 400) and floor.grid.blocked.any()
