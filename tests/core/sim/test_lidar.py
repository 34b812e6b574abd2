import math

import numpy as np
import pytest

from expertnav.core.config import SimConfig
from expertnav.core.sim import BatchSim
from expertnav.core.geometry import obstacles_to_primitives
from expertnav.core.sim.lidar import BEAM_ANGLES, bag_scan, cast_numpy, channel_slopes
from expertnav.core.worlds import Obstacle, parse_world


def _cast(kernel, pose, obstacles, mode="2d", z0=0.3):
    p = obstacles_to_primitives(obstacles)
    n = pose.shape[0]
    rep = lambda a: np.broadcast_to(a, (n,) + a.shape).copy()  # noqa: E731
    return kernel(pose, rep(p.segs), rep(p.seg_h), rep(p.circles), rep(p.circ_h), z0, channel_slopes(mode))


@pytest.mark.parametrize("kernel", [cast_numpy])
def test_known_distances(kernel):
    # a wall 3 m ahead (x = 3) and a pillar of radius 0.5 at 2 m to the left
    obs = [Obstacle(type="segment", start=(3.0, -5.0), end=(3.0, 5.0)),
           Obstacle(type="circle", center=(0.0, 2.0), radius=0.5)]
    r = _cast(kernel, np.array([[0.0, 0.0, 0.0]]), obs)[0]
    ahead = np.argmin(np.abs(BEAM_ANGLES))
    assert r[ahead] == pytest.approx(3.0 / math.cos(BEAM_ANGLES[ahead]), abs=1e-9)
    assert r[-1] == pytest.approx(2.0 - 0.5, abs=2e-3)  # +89.5 deg beam hits the pillar
    assert r[0] == pytest.approx(3.0 / math.cos(BEAM_ANGLES[0]), rel=1e-9) or r[0] == 10.0


def test_low_obstacle_seen_in_3d_missed_in_2d():
    w = parse_world({"name": "low", "size": [10, 10],
                     "obstacles": [{"type": "box", "center": [2.0, 5.0], "size": [0.4, 2.0], "height": 0.15}]})
    for mode, seen in (("2d", False), ("3d", True)):
        sim = BatchSim(w, 1, SimConfig(lidar_noise=0.0, lidar_mode=mode, mount_height=0.3))
        sim.reset(start=[[0.5, 5.0, 0.0]], goal=[[9.0, 9.0]])
        ahead = sim.scan[0, 85:95]
        if seen:
            assert ahead.max() < 1.5  # the box face is 1.3 m ahead; downward channels see it
        else:
            assert ahead.min() == 10.0


def test_3d_drops_floor_returns():
    w = parse_world({"name": "empty", "size": [30, 30], "obstacles": []})
    sim = BatchSim(w, 1, SimConfig(lidar_noise=0.0, lidar_mode="3d"))
    sim.reset(start=[[15.0, 15.0, 0.0]], goal=[[20.0, 20.0]])
    assert (sim.scan == 10.0).all()


def test_bag_scan_min_and_nan():
    scan = np.arange(180, dtype=float)[::-1].copy()
    bags = bag_scan(scan)
    assert bags.shape == (20,)
    np.testing.assert_array_equal(bags, scan.reshape(20, 9).min(1))
    scan[0:9] = np.nan
    scan[9] = np.nan
    b = bag_scan(scan)
    assert np.isnan(b[0]) and b[1] == scan[10:18].min()
    with pytest.raises(ValueError):
        bag_scan(np.zeros(101))


def test_beams_through_a_shared_vertex_do_not_leak():
    """A beam aimed exactly at a vertex two edges of a polygon share, entering the polygon there,
    stops at the vertex: rounding may put it just past the end of both edges (t = 1 + 2e-16 on
    one, -5e-16 on the other), which used to let it through to the far side, in both backends."""
    from expertnav.core.geometry import inside_shapes

    arena = parse_world({"name": "polys", "size": [12, 12], "obstacles": [
        {"type": "box", "center": [3.0, 3.0], "size": [1.2, 0.8], "yaw": 0.3},
        {"type": "polygon", "points": [[8.2, 2.0], [10.0, 2.0], [10.0, 2.6], [8.8, 2.6], [8.8, 4.2], [8.2, 4.2]]},
        {"type": "polygon", "points": [[2.2, 6.3], [3.8, 6.5], [2.8, 7.8]]},
        {"type": "box", "center": [9.3, 7.0], "size": [0.8, 1.6], "yaw": -0.4},
        {"type": "polygon", "points": [[7.0, 4.5], [8.2, 4.6], [7.6, 5.5]]}]})
    n = 8000
    sim = BatchSim(arena, n, SimConfig(lidar_noise=0.0))
    st = sim.static
    rng = np.random.default_rng(0)
    vertex = st.segs[rng.integers(0, st.segs.shape[0], n), :2]
    dist, bearing = rng.uniform(0.5, 8.0, n), rng.uniform(-math.pi, math.pi, n)
    p = vertex - dist[:, None] * np.stack([np.cos(bearing), np.sin(bearing)], 1)
    d_v = np.hypot(*(vertex - p).T)
    u = (vertex - p) / d_v[:, None]
    enters = (inside_shapes(vertex + 1e-7 * u, st.segs, st.shape, st.n_shapes)
              & ~inside_shapes(p, st.segs, st.shape, st.n_shapes))
    assert enters.sum() > 1500
    aim = np.arctan2(u[:, 1], u[:, 0])
    beam = rng.integers(0, 180, n)  # the kernel: any beam
    sim.reset(seeds=range(n), start=np.column_stack([p, aim - BEAM_ANGLES[beam]]), goal=np.full((n, 2), -50.0))
    kernel = sim.scan[np.arange(n), beam]
    pose = np.column_stack([p, aim - BEAM_ANGLES[90]])  # the reference: beam 90, all envs at once
    rep = lambda a: np.broadcast_to(a, (n,) + a.shape)  # noqa: E731
    ref = cast_numpy(pose, rep(st.segs), rep(st.seg_h), np.zeros((n, 0, 3)), np.zeros((n, 0)), 0.3,
                     channel_slopes("2d"), angles=BEAM_ANGLES[90:91])[:, 0]
    for got in (kernel, ref):
        assert not (enters & (got > d_v + 1e-6)).any(), np.flatnonzero(enters & (got > d_v + 1e-6))
