"""Occupancy grids: frames, drawing a world into cells, the clearance field and the grid ray cast,
checked against the exact segment / circle geometry the simulator uses."""

import math

import numpy as np
import pytest
from skimage.measure import label

from expertnav.core.geometry import clearance, obstacles_to_primitives
from expertnav.core.shapes import Obstacle
from expertnav.core.sim.lidar import BEAM_ANGLES, cast_numpy, channel_slopes
from expertnav.core.worlds import export_map, load_world, parse_world
from expertnav.core.worlds.grid import (FREE, OCCUPIED, UNKNOWN, OccupancyGrid, cast_grid, clearance_grid,
                                        obstacle_mask, rasterize)


def test_frames_round_trip_with_a_turned_negative_origin():
    g = OccupancyGrid(np.zeros((30, 40), np.int8), 0.1, (-2.0, -1.5, 0.4))
    cells = np.array([[0, 0], [29, 39], [12, 7]])
    assert np.array_equal(g.world_to_cell(g.cell_to_world(cells)), cells)
    # the origin is the lower-left corner of cell (0, 0); +x of the grid runs along yaw
    assert np.array_equal(g.world_to_cell([[-2.0 + 0.05 * math.cos(0.4) - 0.05 * math.sin(0.4),
                                            -1.5 + 0.05 * math.sin(0.4) + 0.05 * math.cos(0.4)]]), [[0, 0]])
    assert np.allclose(g.corners()[1], [-2.0 + 4.0 * math.cos(0.4), -1.5 + 4.0 * math.sin(0.4)])
    assert g.contains(np.array([[0, 0], [29, 39], [30, 0], [0, -1]])).tolist() == [True, True, False, False]
    x0, y0, x1, y1 = OccupancyGrid(np.zeros((30, 40), np.int8), 0.1, (-2.0, -1.5, 0.0)).bounds()
    assert (x0, y0) == (-2.0, -1.5) and math.isclose(x1, 2.0) and math.isclose(y1, 1.5)
    with pytest.raises(ValueError, match="resolution"):
        OccupancyGrid(np.zeros((2, 2), np.int8), 0.0)
    with pytest.raises(ValueError, match="unknown"):
        OccupancyGrid(np.zeros((2, 2), np.int8), 0.1, unknown="maybe")
    assert not g.data.flags.writeable
    with pytest.raises(ValueError, match="occupancy values"):
        OccupancyGrid(np.array([[255]], np.uint8), 0.1)


def _one(ob: Obstacle, size=(4.0, 4.0), res=0.05) -> OccupancyGrid:
    """The grid of one obstacle on a free 4 m x 4 m map."""
    empty = OccupancyGrid(np.zeros((round(size[1] / res), round(size[0] / res)), np.int8), res)
    return OccupancyGrid(np.where(obstacle_mask([ob], empty), OCCUPIED, FREE), res)


@pytest.mark.parametrize("angle", [0.0, 0.3, math.pi / 4, 1.0, math.pi / 2, 2.5])
def test_a_thin_segment_is_at_least_one_cell_wide_and_ray_tight(angle):
    c, s = math.cos(angle), math.sin(angle)
    a, b = (2.0 - 1.5 * c, 2.0 - 1.5 * s), (2.0 + 1.5 * c, 2.0 + 1.5 * s)
    g = _one(Obstacle(type="segment", start=a, end=b))
    occ = g.blocked
    assert label(occ, connectivity=2).max() == 1  # one 8-connected line
    # every point of the segment is in an occupied cell or next to one
    pts = np.linspace(a, b, 200)
    near = np.zeros_like(occ)
    near[1:-1, 1:-1] = occ[1:-1, 1:-1] | occ[:-2, 1:-1] | occ[2:, 1:-1] | occ[1:-1, :-2] | occ[1:-1, 2:]
    assert g.lookup(near | occ, pts, False).all()
    # rays across it from both sides, at any angle, stop within ~1.5 cells of it
    rng = np.random.default_rng(0)
    t = rng.uniform(0.1, 0.9, 200)
    on = np.array(a) + t[:, None] * (np.array(b) - np.array(a))
    side = rng.choice([-1.0, 1.0], 200)
    cross = rng.uniform(0.3, math.pi - 0.3, 200)  # the angle between the ray and the segment
    heading = angle + side * cross
    start = on - 0.8 * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    r = cast_grid(g, np.c_[start, heading], np.zeros(1), 5.0)[:, 0]
    tol = 1.5 * g.resolution / np.sin(cross)
    assert (r <= 0.8 + tol).all() and (r > 0.8 - tol).all()


def test_closed_shapes_fill_their_area_and_thin_ones_stay_tight():
    res = 0.05
    box = _one(Obstacle(type="box", center=(2.0, 2.0), size=(1.2, 0.6), yaw=0.5))
    assert abs(box.blocked.sum() * res ** 2 - 0.72) < 0.05 * 0.72
    disc = _one(Obstacle(type="circle", center=(1.3, 2.7), radius=0.5))
    assert abs(disc.blocked.sum() * res ** 2 - math.pi * 0.25) < 0.05 * math.pi * 0.25
    # a closed wall 3 cm thick at 45 deg has no cell centres to speak of: its outline is drawn
    wall = _one(Obstacle(type="wall", start=(0.5, 0.5), end=(3.5, 3.5), thickness=0.03))
    assert label(wall.blocked, connectivity=2).max() == 1
    r = cast_grid(wall, [[3.0, 1.0, math.pi / 2], [1.0, 3.0, 0.0]], np.zeros(1), 5.0)[:, 0]
    assert np.allclose(r, 2.0, atol=2 * res)
    # even-odd: the middle of a square drawn twice around is free... and a concave polygon's notch too
    u = _one(Obstacle(type="polygon", points=((1, 1), (3, 1), (3, 3), (2.6, 3), (2.6, 1.4), (1.4, 1.4), (1.4, 3),
                                              (1, 3))))
    assert not u.lookup(u.blocked, [[2.0, 2.5]], True)[0] and u.lookup(u.blocked, [[2.0, 1.2]], False)[0]


def test_rasterize_a_world_and_its_map_over_obstacles(tmp_path):
    w = load_world("training_arena")
    g = rasterize(w)
    assert g.shape == (240, 240) and g.resolution == 0.05 and g.origin == (0.0, 0.0, 0.0)
    prims = obstacles_to_primitives(w.obstacles)
    # every occupied cell's centre is within half a cell's diagonal of an obstacle (none lies in
    # the bundled worlds' shapes thinner than two cells), and every free cell's centre is outside
    occ = g.cell_to_world(np.argwhere(g.blocked))
    assert clearance(occ, prims).max() <= g.resolution * math.sqrt(0.5) + 1e-9
    free = g.cell_to_world(np.argwhere(~g.blocked))
    assert (clearance(free, prims) > 0).all()
    # obstacles lower than min_height are left out
    low = rasterize(w, min_height=0.7)
    assert low.blocked.sum() < g.blocked.sum()
    # a world over the map: the map's cells with the world's own obstacles drawn over them
    y = export_map("training_arena", tmp_path)
    (tmp_path / "over.yaml").write_text("name: over\nmap: training_arena.yaml\n"
                                        "obstacles: [{type: box, center: [6.0, 8.0], size: [1.0, 1.0]}]\n")
    over = rasterize(load_world(tmp_path / "over.yaml"))
    extra = over.blocked & ~g.blocked
    assert y.exists() and extra.any() and (over.blocked >= g.blocked).all()
    assert np.allclose(over.cell_to_world(np.argwhere(extra)).mean(axis=0), [6.0, 8.0], atol=0.05)
    coarse = rasterize(load_world(y), resolution=0.1)
    assert coarse.shape == (120, 120) and coarse.resolution == 0.1


def test_clearance_grid():
    d = np.zeros((9, 9), np.int8)
    d[4, 4] = OCCUPIED
    g = OccupancyGrid(d, 0.1, unknown="free")
    c = clearance_grid(g)
    assert c[4, 4] == 0 and math.isclose(c[4, 7], 0.25) and math.isclose(c[8, 8], math.hypot(0.4, 0.4) - 0.05)
    # off-grid cells count as unknown: they block when unknown cells do
    blocking_edges = clearance_grid(OccupancyGrid(np.zeros((9, 9), np.int8), 0.1))
    assert math.isclose(blocking_edges[4, 0], 0.05) and math.isclose(blocking_edges[4, 4], 0.45)
    assert np.isinf(clearance_grid(OccupancyGrid(np.zeros((3, 3), np.int8), 0.1, unknown="free"))).all()
    d[0, 0] = UNKNOWN
    assert clearance_grid(OccupancyGrid(d, 0.1))[0, 1] == pytest.approx(0.05)
    assert clearance_grid(OccupancyGrid(d, 0.1, unknown="free"))[0, 1] == pytest.approx(math.hypot(0.4, 0.3) - 0.05)


def test_cast_grid_known_answers():
    d = np.zeros((20, 30), np.int8)
    d[:, 25] = OCCUPIED  # a wall whose face is at x = 2.5 (grid frame)
    d[5, 5] = UNKNOWN
    for origin in ((0.0, 0.0, 0.0), (-3.0, 2.0, 0.0), (1.0, -1.0, 0.7)):
        g = OccupancyGrid(d, 0.1, origin, unknown="free")
        pose = g.from_grid_frame(np.array([[10.0, 10.0]]))[0]  # (1.0, 1.0) in the grid frame
        yaw = origin[2]
        r = cast_grid(g, [[*pose, yaw]], np.array([0.0, 0.3, math.pi, math.pi / 2]), 4.0)[0]
        # to the wall 1.5 m ahead; 1.5 / cos(0.3) (its face); behind and sideways nothing (unknown off-grid is free)
        assert np.allclose(r, [1.5, 1.5 / math.cos(0.3), 4.0, 4.0], atol=1e-9)
        g_occ = g.with_unknown("occupied")  # off-grid now blocks: the edges 1.0 m behind, 1.0 m to the side
        assert np.allclose(cast_grid(g_occ, [[*pose, yaw]], np.array([math.pi, math.pi / 2]), 4.0)[0], [1.0, 1.0])
        # a start in a blocked cell is 0; the unknown cell blocks only when unknown cells do
        assert cast_grid(g, [[*g.cell_to_world([[5, 25]])[0], 0.0]], np.zeros(1))[0, 0] == 0.0
        below = g.from_grid_frame(np.array([[5.5, 2.0]]))[0]
        assert cast_grid(g, [[*below, yaw + math.pi / 2]], np.zeros(1), 1.0)[0, 0] == 1.0
        assert math.isclose(cast_grid(g_occ, [[*below, yaw + math.pi / 2]], np.zeros(1), 1.0)[0, 0], 0.3)


def _exact(world, poses):
    p = obstacles_to_primitives(world.obstacles)
    n = len(poses)
    b = lambda a: np.broadcast_to(a, (n,) + a.shape)  # noqa: E731
    return cast_numpy(poses, b(p.segs), b(p.seg_h), b(p.circles), b(p.circ_h), 0.3, channel_slopes("2d"), 10.0)


@pytest.mark.parametrize("name", ["training_arena", "expert_hall"])
def test_round_trip_through_a_map_file_agrees_with_the_exact_ray_cast(tmp_path, name):
    """A bundled world drawn into a 5 cm map_server map (PGM + YAML), loaded back as a world: its
    grid ray cast against the simulator's exact segment / circle cast from 200 random poses (180
    beams each). Asserted:

    - the map file holds exactly the rasterized cells;
    - every grid hit lies within 1.25 cells of an exact obstacle outline, and every exact hit within
      1.25 cells of a blocked cell (centre-in cells are within half a diagonal, 0.71 cell, of the
      shape; measured 0.68 and 0.91);
    - ranges: at least 93% of the beams within one cell, 98% within two (measured over two seeds
      94.3-98.0% and 98.3-98.9%), the median error under a quarter cell (measured 0). Not every
      beam: one that runs along a wall at a small angle meets the staircase of cells up to
      half a cell / sin(angle) early or late, and one that passes a corner by less than a cell
      hits the corner's cells where the exact ray goes by (or the other way round), its range off
      by metres although both hit points are within a cell of both maps' obstacles, as the second
      check asserts.
    """
    world = load_world(name)
    y = export_map(name, tmp_path)
    back = load_world(y)
    assert back.grid is not None and back.obstacles == () and back.name == name
    assert np.array_equal(back.grid.data, rasterize(world).data) and back.size == world.size
    g, res = back.grid, back.grid.resolution

    rng = np.random.default_rng(7)
    x0, y0, x1, y1 = world.bounds
    pts = rng.uniform([x0, y0], [x1, y1], size=(3000, 2))
    pts = pts[clearance(pts, obstacles_to_primitives(world.obstacles)) > 0.3][:200]
    poses = np.c_[pts, rng.uniform(-math.pi, math.pi, len(pts))]
    r_grid, r_exact = cast_grid(g, poses, BEAM_ANGLES, 10.0), _exact(world, poses)

    u = np.stack([np.cos(poses[:, 2, None] + BEAM_ANGLES), np.sin(poses[:, 2, None] + BEAM_ANGLES)], axis=-1)
    hit_grid = poses[:, None, :2] + r_grid[..., None] * u
    hit_exact = poses[:, None, :2] + r_exact[..., None] * u
    prims = obstacles_to_primitives(world.obstacles)
    assert clearance(hit_grid[r_grid < 10.0], prims).max() <= 1.25 * res
    assert g.lookup(clearance_grid(g), hit_exact[r_exact < 10.0], 0.0).max() <= 1.25 * res
    err = np.abs(r_grid - r_exact) / res
    assert (err <= 1).mean() >= 0.93 and (err <= 2).mean() >= 0.98 and np.median(err) < 0.25
