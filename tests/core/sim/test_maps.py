"""BatchSim on occupancy grids: the grid DDA kernel, scans against the shape world a map was drawn
from, collisions with map walls, spawn clearance, and the two backends."""

import dataclasses
import math

import numpy as np
import pytest

from expertnav.core.config import SimConfig
from expertnav.core.constants import MAX_RANGE, ROBOT_RADIUS
from expertnav.core.geometry import clearance, obstacles_to_primitives
from expertnav.core.sim import BatchSim, kernels
from expertnav.core.sim.lidar import BEAM_ANGLES
from expertnav.core.shapes import Mover
from expertnav.core.worlds import (OccupancyGrid, World, cast_grid, clearance_grid, export_map, load_world,
                                   world_from_map)


@pytest.fixture(scope="module")
def arena_map(tmp_path_factory):
    """training_arena drawn into a 5 cm map_server map (PGM + YAML), loaded back as a map world."""
    return load_world(export_map("training_arena", tmp_path_factory.mktemp("maps")))


def _turned_grid(unknown="occupied"):
    """A 6 m x 4 m map at 0.1 m, turned by 0.3 rad about a negative origin: walls round it, a
    block in the middle and an unknown patch."""
    data = np.zeros((40, 60), np.int8)
    data[:2], data[-2:], data[:, :2], data[:, -2:] = 100, 100, 100, 100
    data[15:25, 25:35] = 100
    data[30:36, 5:12] = -1
    return OccupancyGrid(data, 0.1, (-2.0, -1.5, 0.3), unknown)


def _map_world(grid, movers=()):
    """A world of ``grid`` alone (as world_from_map builds one)."""
    x0, y0, x1, y1 = grid.bounds()
    return World(name="g", size=(x1 - x0, y1 - y0), obstacles=(), movers=movers, origin=(x0, y0), grid=grid)


def _sim_on(grid, n, backend="numba", **kw):
    return BatchSim(_map_world(grid), n, SimConfig(backend=backend, **kw))


@pytest.mark.parametrize("unknown", ["occupied", "free"])
def test_grid_kernel_matches_cast_grid(unknown):
    """The kernels' DDA agrees with the NumPy reference cast_grid to rounding, on a turned grid with a
    negative origin, from poses on and off it (unknown space blocking or not), one in a wall."""
    grid = _turned_grid(unknown)
    sim = _sim_on(grid, 1, lidar_noise=0.0)
    rng = np.random.default_rng(3)
    xy = grid.from_grid_frame(rng.uniform([-5.0, -5.0], [65.0, 45.0], (300, 2)))  # on the grid and round it
    poses = np.c_[xy, rng.uniform(-math.pi, math.pi, 300)]
    poses[0, :2] = grid.cell_to_world([20, 30])  # inside the block
    ref = cast_grid(grid, poses, BEAM_ANGLES, MAX_RANGE)
    got = np.empty_like(ref)
    bx, by = np.empty(180), np.empty(180)
    for i, (x, y, yaw) in enumerate(poses):
        c, s = math.cos(yaw), math.sin(yaw)
        bx[:] = c * kernels.BEAM_COS - s * kernels.BEAM_SIN
        by[:] = s * kernels.BEAM_COS + c * kernels.BEAM_SIN
        got[i] = MAX_RANGE
        kernels._grid_cast(x, y, bx, by, got[i], 0, sim.grids.maps, 0.3, np.zeros(1), True)
    assert (ref > 0).mean() > 0.5 and ((ref > 0) & (ref < MAX_RANGE)).mean() > 0.3  # walls seen from free space
    assert (ref == MAX_RANGE).any() == (unknown == "free")  # off the grid: open only when unknown is free
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)
    assert got[0].max() == 0.0
    if kernels.numba is not None:  # without Numba the kernel runs as plain Python: the same ranges
        py = np.full(180, MAX_RANGE)
        x, y, yaw = poses[1]
        c, s = math.cos(yaw), math.sin(yaw)
        bx[:] = c * kernels.BEAM_COS - s * kernels.BEAM_SIN
        by[:] = s * kernels.BEAM_COS + c * kernels.BEAM_SIN
        kernels._grid_cast.py_func(x, y, bx, by, py, 0, sim.grids.maps, 0.3, np.zeros(1), True)
        np.testing.assert_allclose(py, got[1], rtol=0, atol=1e-12)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_scans_on_a_map_agree_with_the_shape_world(arena_map, backend):
    """BatchSim on the map of training_arena (exported and loaded back) against BatchSim on the
    shape world, from the same 64 poses: every map hit within 1.25 cells of the exact obstacles
    and most beams within a cell, as the grid round trip (tests/core/test_grid.py)."""
    world = load_world("training_arena")
    n = 64
    a = BatchSim(world, n, SimConfig(backend=backend, lidar_noise=0.0))
    a.reset(seeds=range(n), place_movers=False)
    m = BatchSim(arena_map, n, SimConfig(backend=backend, lidar_noise=0.0))
    m.reset(start=a.pose, goal=a.goal)
    assert arena_map.obstacles == () and m.segs.shape[1] == 0  # the map world has only its grid
    res = arena_map.grid.resolution
    u = np.stack([np.cos(a.pose[:, 2, None] + BEAM_ANGLES), np.sin(a.pose[:, 2, None] + BEAM_ANGLES)], axis=-1)
    hit = a.pose[:, None, :2] + m.scan[..., None] * u
    prims = obstacles_to_primitives(world.obstacles)
    assert (m.scan < MAX_RANGE).mean() > 0.5
    assert clearance(hit[m.scan < MAX_RANGE], prims).max() <= 1.25 * res
    err = np.abs(m.scan - a.scan) / res
    assert (err <= 1).mean() >= 0.93 and np.median(err) < 0.25


def test_driving_into_a_map_wall_collides():
    """A robot driving straight at a map wall collides (body overlap or l_min) before reaching it,
    on both backends at the same step; the scan shows the wall ahead shrinking."""
    grid = _turned_grid()
    steps = {}
    for backend in ("numpy", "numba"):
        sim = _sim_on(grid, 1, backend, lidar_noise=0.0)
        start = grid.from_grid_frame([[10.0, 20.0]])[0]  # 1 m in from the left wall, heading at it
        sim.reset(start=[[start[0], start[1], 0.3 + math.pi]], goal=grid.from_grid_frame([[45.0, 20.0]]))
        ahead = [sim.scan[0, 88:92].min()]
        for t in range(1, 40):
            r = sim.step(np.array([[0.5, 0.0]]))
            ahead.append(r.scan[0, 88:92].min())
            if r.collision[0]:
                break
        assert r.collision[0] and not r.goal[0]
        assert 0.3 < ahead[0] < 0.9 and np.all(np.diff(ahead) < 0)
        steps[backend] = t
        # the body check alone: the clearance field at the centre under the radius
        assert sim.body_overlap()[0] or r.l_min[0] < 0.3
    assert steps["numpy"] == steps["numba"]


def test_spawns_keep_the_grid_clearance():
    """Starts, goals and movers on a map world keep the spawn clearance from the map's blocked cells
    (by the clearance field) and land in free space, for 200 resets."""
    grid = _turned_grid()
    sim = BatchSim(_map_world(grid, (Mover(type="box", count=2),)), 200)
    sim.reset(seeds=range(200))
    clear = clearance_grid(grid)
    need = sim.world.spawn.clearance
    for xy in (sim.pose[:, :2], sim.goal):
        assert grid.lookup(clear, xy, 0.0).min() >= need
    movers = sim.mover_pose[:, :, :2].reshape(-1, 2)
    assert grid.lookup(clear, movers, 0.0).min() >= sim._mover_placement.static_clearance.min()
    d = np.hypot(*(sim.goal - sim.pose[:, :2]).T)
    assert d.min() >= sim.goal_distance[0] - 1e-9 and d.max() <= sim.goal_distance[1] + 1e-9


def test_numpy_and_numba_agree_on_a_map_world_with_movers(arena_map):
    """Both backends step a map world with movers (3-D lidar too) to the same scans, flags and poses."""
    world = dataclasses.replace(arena_map, movers=(Mover(type="box", count=3), Mover(type="circle", count=1)))
    rng = np.random.default_rng(0)
    vw = rng.uniform([0.0, -1.0], [1.0, 1.0], size=(60, 8, 2))
    for mode in ("2d", "3d"):
        sims = [BatchSim(world, 8, SimConfig(backend=b, lidar_mode=mode)) for b in ("numpy", "numba")]
        for s in sims:
            s.reset(seeds=range(8))
        ends = 0
        for t in range(60):
            r = [s.step(vw[t]) for s in sims]
            np.testing.assert_allclose(r[0].scan, r[1].scan, rtol=0, atol=1e-9)
            assert np.array_equal(r[0].collision, r[1].collision) and np.array_equal(r[0].goal, r[1].goal)
            done = r[1].done
            ends += done.sum()
            if done.any():
                for s in sims:
                    s.reset(mask=done)
        assert ends > 0


def test_a_map_only_world_from_a_file_has_obstacles(arena_map, tmp_path):
    """A map_server YAML loaded on its own (world_from_map) gives a simulator whose lidar sees walls."""
    w = world_from_map(arena_map.source)
    sim = BatchSim(w, 4)
    sim.reset(seeds=range(4))
    assert (sim.scan < MAX_RANGE).any() and sim.grids.any
    assert grid_clear_ok(w, sim.pose[:, :2])


def grid_clear_ok(world, xy):
    return (world.grid.lookup(clearance_grid(world.grid), xy, 0.0) >= ROBOT_RADIUS).all()


def test_expertnav_train_runs_on_a_map_world(arena_map, tiny_train):
    """`expertnav train` with env.world a map_server map file: a tiny budget trains to its end."""
    done = tiny_train(arena_map.source)
    assert done["step"] == 200 and done["updates"] > 0


def test_grid_kernel_matches_cast_grid_on_a_building_floor():
    """On a generated floor rasterized at 5 cm (halls where beams jump far by the clearance field,
    furniture, thin walls), the simulator's scans are cast_grid's to rounding."""
    from expertnav.bench.sim import building_map_world

    world = building_map_world(seed=3, size=(20.0, 15.0))
    sim = BatchSim(world, 64, SimConfig(lidar_noise=0.0))
    sim.reset(seeds=range(64))
    ref = cast_grid(world.grid, sim.pose, BEAM_ANGLES, MAX_RANGE)
    assert (ref > 2.0).mean() > 0.2  # long beams: the skipping is exercised
    np.testing.assert_allclose(sim.scan, ref, rtol=0, atol=1e-9)
