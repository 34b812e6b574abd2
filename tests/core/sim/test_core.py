import math

import numpy as np
import pytest

from expertnav.core.config import SimConfig
from expertnav.core.sim import BatchSim, unicycle, wrap_angle
from expertnav.core.geometry import clearance
from expertnav.core.worlds import parse_world


def test_unicycle_is_exact_arc():
    pose = np.array([[1.0, 2.0, 0.3]])
    v, w = np.array([0.8]), np.array([0.9])
    p = pose
    for _ in range(10):
        p = unicycle(p, v, w, 0.1)
    # one step of 1 s along the same arc lands on the same point
    q = unicycle(pose, v, w, 1.0)
    np.testing.assert_allclose(p, q, atol=1e-12)
    # closed form: centre of the circle of radius v/w
    R = 0.8 / 0.9
    cx, cy = 1.0 - R * math.sin(0.3), 2.0 + R * math.cos(0.3)
    assert math.hypot(p[0, 0] - cx, p[0, 1] - cy) == pytest.approx(R, abs=1e-12)
    straight = unicycle(pose, np.array([1.0]), np.array([0.0]), 0.1)
    np.testing.assert_allclose(straight[0, :2], [1.0 + 0.1 * math.cos(0.3), 2.0 + 0.1 * math.sin(0.3)])


def test_wrap_angle_range():
    x = np.array([-np.pi, np.pi, 3 * np.pi, -3 * np.pi + 1e-9, 0.0, 7.0])
    y = wrap_angle(x)
    assert ((y > -np.pi) & (y <= np.pi)).all()
    np.testing.assert_allclose(np.cos(y), np.cos(x), atol=1e-9)


def test_wrap_angle_just_above_pi_and_same_bits_elsewhere():
    """Angles a few ulps above pi (+ 2 k pi) used to wrap to -pi; now pi, in both backends' wrap,
    while every other angle wraps to the very bits of the former pi - mod(pi - x, 2 pi)."""
    from expertnav.method.demos.schema import wrap_angle as demo_wrap
    from expertnav.core.sim import kernels

    @kernels.njit
    def kernel_wrap(x):
        out = np.empty_like(x)
        for i in range(x.size):
            out[i] = kernels._wrap(x[i])
        return out

    above = np.array([np.nextafter(np.pi, 4), np.pi + 4e-16, np.nextafter(-np.pi, 4) + 2 * np.pi])
    for f in (wrap_angle, demo_wrap, kernel_wrap):
        y = f(above)
        assert ((y > -np.pi) & (y <= np.pi)).all(), (f, y)
    assert wrap_angle(float(above[0])) == np.pi and kernels._wrap.py_func(float(above[0])) == np.pi
    x = np.random.default_rng(0).uniform(-10, 10, 10**6)
    x[:6] = [np.pi, -np.pi, 3 * np.pi, -3 * np.pi, 0.0, 10.0]
    former = np.pi - np.mod(np.pi - x, 2.0 * np.pi)
    for f in (wrap_angle, demo_wrap, kernel_wrap):
        assert np.array_equal(f(x).view(np.int64), former.view(np.int64))


def _rollout(sim, steps, rng):
    out = []
    for _ in range(steps):
        vw = np.stack([rng.uniform(0, 1, sim.num_envs), rng.uniform(-1, 1, sim.num_envs)], 1)
        r = sim.step(vw)
        out.append(r.obs.copy())
        sim.reset(mask=r.done)
    return np.array(out)


def test_same_seed_bit_identical():
    a = BatchSim("training_arena", 3)
    b = BatchSim("training_arena", 3)
    a.reset(seeds=[5, 6, 7])
    b.reset(seeds=[5, 6, 7])
    ra, rb = _rollout(a, 120, np.random.default_rng(1)), _rollout(b, 120, np.random.default_rng(1))
    assert np.array_equal(ra, rb)
    c = BatchSim("training_arena", 3)
    c.reset(seeds=[5, 6, 8])
    rc = _rollout(c, 120, np.random.default_rng(1))
    assert np.array_equal(ra[:, :2], rc[:, :2]) and not np.array_equal(ra[:, 2], rc[:, 2])


def test_env_k_of_batch_matches_single():
    seeds = [11, 12, 13, 14]
    batch = BatchSim("training_arena", 4)
    batch.reset(seeds=seeds)
    rng = np.random.default_rng(3)
    vws = [np.stack([rng.uniform(0, 1, 4), rng.uniform(-1, 1, 4)], 1) for _ in range(150)]
    ob = []
    for vw in vws:
        r = batch.step(vw)
        ob.append(r.obs.copy())
        batch.reset(mask=r.done)
    ob = np.array(ob)
    for k, s in enumerate(seeds):
        single = BatchSim("training_arena", 1)
        single.reset(seeds=[s])
        for t, vw in enumerate(vws):
            r = single.step(vw[k:k + 1])
            assert np.array_equal(r.obs[0], ob[t, k]), (k, t)
            single.reset(mask=r.done)


def test_episode_ends():
    w = parse_world({"name": "box", "size": [10, 10], "boundary": {"thickness": 0.2},
                     "obstacles": [{"type": "box", "center": [5.0, 5.0], "size": [1.0, 1.0]}]})
    sim = BatchSim(w, 3, SimConfig(lidar_noise=0.0, max_steps=40))
    sim.reset(start=[[2.0, 5.0, 0.0], [2.0, 2.0, 0.0], [8.0, 8.0, math.pi]],
              goal=[[8.0, 2.0], [2.5, 2.0], [8.0, 9.0]])
    ends = {}
    for t in range(45):
        r = sim.step(np.array([[1.0, 0.0], [0.5, 0.0], [0.0, 0.5]]))
        for k, flag in enumerate(zip(r.goal, r.collision, r.truncated)):
            if any(flag) and k not in ends:
                ends[k] = (["goal", "collision", "timeout"][int(np.argmax(flag))], t + 1)
        sim.reset(mask=r.done & np.array([k not in ends for k in range(3)]))
    assert ends[0][0] == "collision"  # drives into the box: box face at x = 4.5
    assert ends[1] == ("goal", 5)  # 0.5 m at 0.05 m per step: delta < 0.3 after 5 steps
    assert ends[2] == ("timeout", 40)  # spinning in place


def test_body_overlap_behind_is_collision():
    # the lidar looks forward; a wall right behind the robot is caught by the body check
    w = parse_world({"name": "wall", "size": [10, 10],
                     "obstacles": [{"type": "wall", "from": [1.0, 0.0], "to": [1.0, 10.0], "thickness": 0.1}]})
    sim = BatchSim(w, 1, SimConfig(lidar_noise=0.0))
    sim.reset(start=[[1.35, 5.0, 0.0]], goal=[[9.0, 5.0]])
    assert sim.scan.min() > 0.3
    r = sim.step(np.array([[0.0, 0.0]]))
    assert not r.collision[0]
    sim.reset(start=[[1.2, 5.0, 0.0]], goal=[[9.0, 5.0]])
    r = sim.step(np.array([[0.0, 0.0]]))
    assert r.collision[0] and r.l_min[0] > 0.3


def test_spawn_clearance_and_distance():
    sim = BatchSim("training_arena", 16, goal_distance=(2.0, 3.0))
    for rep in range(5):
        sim.reset(seeds=range(100 * rep, 100 * rep + 16))
        for k in range(16):
            p = sim.primitives(k)
            c = clearance(np.vstack([sim.pose[k, :2], sim.goal[k]]), p)
            assert (c >= 0.6 - 1e-9).all()
            assert 2.0 <= np.hypot(*(sim.goal[k] - sim.pose[k, :2])) <= 3.0


def test_movers_relocate_every_reset():
    sim = BatchSim("training_arena", 2)
    sim.reset(seeds=[0, 1])
    first = sim.mover_pose.copy()
    assert first.shape == (2, 4, 3)
    sim.reset(mask=np.array([True, False]))
    assert not np.allclose(sim.mover_pose[0], first[0]) and np.array_equal(sim.mover_pose[1], first[1])
    assert len(sim.layout(0)) == 4 and sim.layout(0)[0].type == "box"


def test_state_dict_round_trip_continues_identically():
    a = BatchSim("training_arena", 3)
    a.reset(seeds=[1, 2, 3])
    rng = np.random.default_rng(0)
    _rollout(a, 40, rng)
    st = a.state_dict()
    b = BatchSim("training_arena", 3)
    b.load_state_dict(st)
    ra, rb = _rollout(a, 80, np.random.default_rng(5)), _rollout(b, 80, np.random.default_rng(5))
    assert np.array_equal(ra, rb)
    with pytest.raises(ValueError, match="shape"):
        BatchSim("training_arena", 2).load_state_dict(st)


def test_centre_inside_a_closed_obstacle_is_a_collision():
    """A body whose centre is deep inside a box, thick wall, polygon or mover box (more than 0.25 m
    from its outline) collides, in both backends; the obstacles are lower than the 2-D lidar, so
    only the body check can tell: collision <=> clearance (0 inside) < 0.25 m."""
    low = 0.1
    w = parse_world({"name": "low", "size": [12, 12], "obstacles": [
        {"type": "box", "center": [3.0, 3.0], "size": [2.0, 2.4], "yaw": 0.3, "height": low},
        {"type": "wall", "from": [7.0, 1.0], "to": [11.0, 2.0], "thickness": 1.2, "height": low},
        {"type": "polygon", "height": low, "points": [[1, 6], [5, 6], [5, 11], [3.8, 11], [3.8, 7.2], [1, 7.2]]},
        {"type": "polygon", "height": low, "points": [[7, 6], [7, 10], [11, 8]]},  # clockwise
        {"type": "circle", "center": [9.0, 4.5], "radius": 0.9, "height": low}],
        "movers": [{"type": "box", "size": [1.4, 1.2], "height": low, "count": 2}]})
    rng = np.random.default_rng(2)
    n = 600
    poses = np.stack([rng.uniform(0, 12, n), rng.uniform(0, 12, n), rng.uniform(-np.pi, np.pi, n)], 1)
    flags = []
    for backend in ("numpy", "numba"):
        sim = BatchSim(w, n, SimConfig(backend=backend, lidar_noise=0.0))
        sim.reset(seeds=range(n))
        sim.reset(start=poses, goal=np.full((n, 2), -50.0), place_movers=False)
        r = sim.step(np.zeros((n, 2)))
        assert (r.l_min == 10.0).all()  # the lidar sees none of them
        truth = np.array([clearance(poses[k, :2], sim.primitives(k))[0] < 0.25 for k in range(n)])
        deep = np.array([clearance(poses[k, :2], sim.primitives(k))[0] == 0.0 for k in range(n)])
        assert deep.sum() > 50
        np.testing.assert_array_equal(r.collision, truth)
        flags.append(r.collision)
    np.testing.assert_array_equal(*flags)
