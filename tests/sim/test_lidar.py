import math

import numpy as np
import pytest

from expertnav.config import SimConfig
from expertnav.sim import BatchSim
from expertnav.sim.geometry import obstacles_to_primitives
from expertnav.sim.lidar import BEAM_ANGLES, bag_scan, cast_numpy, channel_slopes
from expertnav.worlds import Obstacle, parse_world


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
