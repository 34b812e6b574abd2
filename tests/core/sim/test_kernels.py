"""The 'numba' backend (fused kernel) against the 'numpy' reference, and the compiled spawn sampler."""

import math

import numpy as np
import pytest

from expertnav.core.config import SimConfig
from expertnav.core.sim import BatchSim
from expertnav.core.sim import kernels
from expertnav.core.geometry import clearance
from expertnav.core.sim.lidar import cast_numpy, channel_slopes
from expertnav.core.sim.noise import gaussian, noise_hash, normal_table
from expertnav.core.sim.spawn import SpawnError
from expertnav.core.worlds import parse_world

WORLDS = ["training_arena", "expert_hall", "scenarios/corner_left", "scenarios/compromised_start"]

#: low and open obstacles, a concave, a clockwise and a self-crossing polygon, circle movers, two regions
MIXED = {
    "name": "mixed", "size": [12, 10], "boundary": {"thickness": 0.2, "height": 1.0},
    "obstacles": [
        {"type": "box", "center": [3.0, 3.0], "size": [1.0, 0.6], "yaw": 0.4, "height": 0.15},
        {"type": "segment", "from": [6.0, 1.0], "to": [6.0, 4.0], "height": 0.5},
        {"type": "wall", "from": [8.0, 6.0], "to": [10.5, 6.0], "height": 0.25},
        {"type": "polygon", "height": 0.8, "points": [[2, 6], [4, 6], [4, 8.5], [3.4, 8.5], [3.4, 6.6], [2, 6.6]]},
        {"type": "polygon", "height": 2.0, "points": [[7, 8], [7.5, 9], [8, 8]]},
        {"type": "circle", "center": [9.0, 3.0], "radius": 0.4, "height": 0.2},
        {"type": "circle", "center": [5.5, 7.0], "radius": 0.3},
        {"type": "polygon", "height": 1.0, "points": [[9, 7.5], [10.5, 9], [10.5, 7.5], [9, 9]]},  # crosses itself
    ],
    "movers": [{"type": "box", "size": [0.5, 0.3], "height": 0.5, "count": 2},
               {"type": "circle", "radius": 0.2, "height": 0.4, "count": 2}],
    "spawn": {"regions": [[0.5, 0.5, 5.5, 9.5], [6.5, 0.5, 11.5, 5.5]], "clearance": 0.5,
              "goal_distance": [1.0, 4.0]},
}


def _pair(world, n, mode, noise=0.01, **kw):
    return [BatchSim(world, n, SimConfig(backend=b, lidar_mode=mode, lidar_noise=noise, **kw))
            for b in ("numpy", "numba")]


@pytest.mark.parametrize("mode", ["2d", "3d"])
@pytest.mark.parametrize("world", WORLDS + ["mixed"])
def test_backends_give_the_same_trajectories(world, mode):
    w = parse_world(MIXED) if world == "mixed" else world
    n = 12
    sims = _pair(w, n, mode)
    for s in sims:
        s.reset(seeds=range(40, 40 + n))
    assert np.array_equal(sims[0].pose, sims[1].pose) and np.array_equal(sims[0].goal, sims[1].goal)
    np.testing.assert_allclose(sims[0].scan, sims[1].scan, rtol=0, atol=1e-9)
    rng = np.random.default_rng(7)
    ends = 0
    for t in range(150):
        vw = np.stack([rng.uniform(-0.2, 1.2, n), rng.uniform(-1.2, 1.2, n)], 1)
        a, b = (s.step(vw) for s in sims)
        for f in ("goal", "collision", "truncated"):
            assert np.array_equal(getattr(a, f), getattr(b, f)), (t, f)
        np.testing.assert_allclose(a.pose, b.pose, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.scan, b.scan, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.l_min, b.l_min, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.obs, b.obs, rtol=0, atol=1e-5)
        np.testing.assert_array_equal(a.vw, b.vw)
        assert np.array_equal(sims[0].steps, sims[1].steps)
        ends += int(a.done.sum())
        for s in sims:
            s.reset(mask=a.done)
        np.testing.assert_allclose(sims[0].scan, sims[1].scan, rtol=0, atol=1e-9)
        assert np.array_equal(sims[0].mover_pose, sims[1].mover_pose)
    assert ends > 0


@pytest.mark.parametrize("mode", ["2d", "3d"])
@pytest.mark.parametrize("world", WORLDS + ["mixed"])
def test_kernel_cast_matches_reference_everywhere(world, mode):
    """Poses anywhere (inside obstacles, on their edges, behind walls), noise-free."""
    w = parse_world(MIXED) if world == "mixed" else world
    n = 48
    sim = BatchSim(w, n, SimConfig(backend="numba", lidar_mode=mode, lidar_noise=0.0))
    sim.reset(seeds=range(n))
    rng = np.random.default_rng(1)
    size = np.asarray(sim.world.size)
    slopes = channel_slopes(mode)
    for rep in range(4):
        pose = np.column_stack([rng.uniform(-0.5, size[0] + 0.5, n), rng.uniform(-0.5, size[1] + 0.5, n),
                                rng.uniform(-np.pi, np.pi, n)])
        if rep == 3:  # on segment end points and mid points, axis-aligned headings
            s = sim.segs[np.arange(n), rng.integers(0, sim.segs.shape[1], n)]
            tt = rng.choice([0.0, 0.5, 1.0], n)[:, None]
            pose[:, :2] = s[:, :2] + tt * (s[:, 2:] - s[:, :2])
            pose[:, 2] = rng.choice([0.0, np.pi / 2, np.pi, -np.pi / 2], n)
        sim.pose[:] = pose
        sim._sense(np.arange(n))
        ref = cast_numpy(pose, sim.segs, sim.seg_h, sim.circles, sim.circ_h, sim.cfg.mount_height, slopes)
        np.testing.assert_allclose(sim.scan, ref, rtol=0, atol=1e-9)
        assert (ref < 10.0).mean() > 0.2


def test_kernel_noise_and_observation_match_reference():
    n = 6
    sim = BatchSim("training_arena", n, SimConfig(backend="numba", lidar_noise=0.05))
    sim.reset(seeds=range(n))
    keys, counters = sim._keys.copy(), sim._counters.copy()
    sim.step(np.tile([[0.4, 0.3]], (n, 1)))
    clean = cast_numpy(sim.pose, sim.segs, sim.seg_h, sim.circles, sim.circ_h, 0.3, channel_slopes("2d"))
    noisy = np.where(clean < 10.0, np.clip(clean + 0.05 * gaussian(keys, counters, 180), 0.0, 10.0), clean)
    np.testing.assert_allclose(sim.scan, noisy, rtol=0, atol=1e-9)
    d = sim.goal - sim.pose[:, :2]
    np.testing.assert_allclose(sim.obs[:, 20], np.hypot(d[:, 0], d[:, 1]), rtol=1e-6)
    assert np.array_equal(sim.obs[:, 22:], sim.last_cmd.astype(np.float32))


def test_noise_table_is_a_standard_normal():
    t = normal_table()
    assert t.size == 4096 and np.all(np.diff(t) > 0) and abs(t.mean()) < 1e-12 and abs(t.std() - 1) < 1e-3
    h = noise_hash(np.array([1, 2, 3], dtype=np.uint64), np.array([0, 5, 9]), 180)
    assert h.dtype == np.uint64 and len(np.unique(h)) == h.size
    z = gaussian(np.arange(1, 200, dtype=np.uint64) * np.uint64(0x9E3779B97F4A7C15), np.arange(199), 180)
    assert abs(z.mean()) < 0.02 and abs(z.std() - 1) < 0.02
    # different counters or keys give different draws
    assert not np.array_equal(gaussian(np.array([7], dtype=np.uint64), np.array([0]), 180),
                              gaussian(np.array([7], dtype=np.uint64), np.array([1]), 180))


def test_fast_arctan_bound():
    x = np.concatenate([np.linspace(-3, 3, 20001), np.geomspace(1e-9, 1e9, 2001), -np.geomspace(1e-9, 1e9, 2001),
                        [0.0, np.inf, -np.inf]])
    err = np.array([abs(kernels._fatan(v) - math.atan(v)) for v in x])
    assert err.max() < 2e-5 < kernels.EPS_IDX * kernels.STEP / 5


def test_spawn_constraints_exact_on_mixed_world():
    w = parse_world(MIXED)
    n = 64
    sim = BatchSim(w, n)
    static = sim.static
    regions = np.asarray(w.regions)
    starts, goals = [], []
    for rep in range(4):
        sim.reset(seeds=range(1000 * rep, 1000 * rep + n))
        for k in range(n):
            prims = sim.primitives(k)
            mp = sim.mover_pose[k]
            for i, m in enumerate(sim.movers):
                r = 0.5 * math.hypot(*m.size) if m.type == "box" else m.radius
                assert clearance(mp[i:i + 1, :2], static)[0] >= r + 0.3 - 1e-9
                if i:
                    assert np.hypot(*(mp[:i, :2] - mp[i, :2]).T).min() >= 2 * r + 0.8 - 1e-9
            c = clearance(np.vstack([sim.pose[k, :2], sim.goal[k]]), prims)
            assert (c >= 0.5 - 1e-9).all()
            assert 1.0 <= np.hypot(*(sim.goal[k] - sim.pose[k, :2])) <= 4.0
            for p in (sim.pose[k, :2], sim.goal[k]):
                x, y = p
                assert ((x >= regions[:, 0]) & (x <= regions[:, 2]) & (y >= regions[:, 1]) & (y <= regions[:, 3])).any()
            starts.append(sim.pose[k].copy())
            goals.append(sim.goal[k].copy())
            assert -np.pi <= sim.pose[k, 2] <= np.pi
    starts = np.array(starts)
    # both regions are used, and starts come close to the clearance limit (the grid is not a margin)
    assert (starts[:, 0] > 6.5).any() and (starts[:, 0] < 5.5).any()
    cl = np.array([clearance(s[None, :2], sim.static)[0] for s in starts])
    assert cl.min() < 0.55


def test_spawn_same_seed_same_layout_and_independent_envs():
    a, b = BatchSim("training_arena", 4), BatchSim("training_arena", 1)
    a.reset(seeds=[3, 4, 5, 6])
    b.reset(seeds=[5])
    assert np.array_equal(a.mover_pose[2], b.mover_pose[0]) and np.array_equal(a.pose[2], b.pose[0])
    assert np.array_equal(a.segs[2], b.segs[0]) and np.array_equal(a.goal[2], b.goal[0])
    # the layout rebuilt from the mover poses is what the lidar sees
    from expertnav.core.geometry import obstacles_to_primitives

    pr = obstacles_to_primitives(a.layout(1))
    assert np.array_equal(pr.segs, a.segs[1, a.static.segs.shape[0]:])


def test_spawn_reports_impossible_worlds():
    w = parse_world({"name": "tight", "size": [2, 2], "boundary": {"thickness": 0.2},
                     "spawn": {"clearance": 0.6, "goal_distance": [1.0, 2.0]}})
    with pytest.raises(SpawnError):
        BatchSim(w, 1).reset(seeds=[0])
    far = parse_world({"name": "far", "size": [4, 4], "spawn": {"clearance": 0.1, "goal_distance": [8.0, 9.0]}})
    with pytest.raises(SpawnError):
        BatchSim(far, 1).reset(seeds=[0])


def test_fixed_start_goal_and_given_poses():
    sim = BatchSim("scenarios/corner_left", 2)
    sim.reset(seeds=[0, 1])
    assert np.array_equal(sim.pose, [[1.0, 1.0, 0.0]] * 2) and np.array_equal(sim.goal, [[7.0, 7.0]] * 2)
    sim = BatchSim("training_arena", 2)
    sim.reset(seeds=[0, 1], start=[[2.0, 2.0, 0.5], [3.0, 9.0, 0.0]], goal=[[5.0, 5.0], [8.0, 8.0]])
    assert np.array_equal(sim.pose, [[2.0, 2.0, 0.5], [3.0, 9.0, 0.0]])
    sim.reset(mask=np.array([False, True]), goal=[[6.0, 1.0]])  # a sampled start, the given goal
    assert np.array_equal(sim.goal[1], [6.0, 1.0]) and np.array_equal(sim.pose[0], [2.0, 2.0, 0.5])
    before = sim.mover_pose.copy()
    sim.reset(place_movers=False)
    assert np.array_equal(sim.mover_pose, before)


def _in_regions(world, pts):
    r = np.asarray(world.regions)
    x, y = pts[:, None, 0], pts[:, None, 1]
    return ((x >= r[:, 0]) & (x <= r[:, 2]) & (y >= r[:, 1]) & (y <= r[:, 3])).any(axis=1)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_one_fixed_end_samples_the_other_within_the_goal_distance(backend):
    """A world's ``start:`` without a goal gets goals 1-4 m from it (MIXED's goal_distance), in the
    regions and with the spawn clearance; ``reset(goal=...)`` without a start gets such starts."""
    n = 48
    only_start = parse_world({**MIXED, "start": [1.5, 1.5, 0.3]})
    for world, kw in ((only_start, {}), (parse_world(MIXED), {"goal": [[2.0, 8.0]] * n})):
        sim = BatchSim(world, n, SimConfig(backend=backend))
        for rep in range(3):
            sim.reset(seeds=range(100 * rep, 100 * rep + n), **kw)
            fixed, free = (sim.pose[:, :2], sim.goal) if world.start else (sim.goal, sim.pose[:, :2])
            assert np.array_equal(fixed, np.broadcast_to(world.start[:2] if world.start else [2.0, 8.0], (n, 2)))
            d = np.hypot(*(free - fixed).T)
            assert ((d >= 1.0) & (d <= 4.0)).all(), d
            assert _in_regions(world, free).all()
            c = np.array([clearance(free[k], sim.primitives(k))[0] for k in range(n)])
            assert (c >= 0.5 - 1e-9).all()
            assert len(np.unique(free[:, 0])) == n  # sampled per env
        if not world.start:
            assert ((sim.pose[:, 2] > -math.pi) & (sim.pose[:, 2] <= math.pi)).all()
            assert np.unique(sim.pose[:, 2]).size == n


def test_movers_keep_clear_of_a_fixed_start_and_goal():
    """Movers keep their covering radius plus the spawn clearance from a fixed start or goal, with
    both fixed and with one (the sampled end then has the clearance from the movers too)."""
    n = 64
    sim = BatchSim("training_arena", n)
    radius = sim._mover_bounds.cover_radius
    s, g = np.array([[6.0, 8.0, 0.0]] * n), np.array([[4.2, 4.6]] * n)
    for kw in ({"start": s, "goal": g}, {"start": s}, {"goal": g}):
        for rep in range(3):
            sim.reset(seeds=range(1000 * rep, 1000 * rep + n), **kw)
            for key, end in (("start", sim.pose[:, :2]), ("goal", sim.goal)):
                if key in kw:
                    d = np.hypot(*(sim.mover_pose[:, :, :2] - end[:, None, :]).transpose(2, 0, 1))
                    assert (d >= radius[None, :] + 0.6).all(), d.min()
                else:
                    assert min(clearance(end[k], sim.primitives(k))[0] for k in range(n)) >= 0.6 - 1e-9
    w = parse_world({**MIXED, "start": [1.5, 1.5, 0.3], "goal": [4.5, 3.0]})
    sim = BatchSim(w, n)
    sim.reset(seeds=range(n))
    for end in (w.start[:2], w.goal):
        d = np.hypot(*(sim.mover_pose[:, :, :2] - np.asarray(end)).transpose(2, 0, 1))
        assert (d >= sim._mover_bounds.cover_radius[None, :] + 0.5).all()


def test_outline_orientation():
    from expertnav.core.sim.core import _outline_orientation

    sim = BatchSim(parse_world(MIXED), 1)
    st = sim.static
    o = _outline_orientation(st.segs, st.shape, st.n_shapes)
    assert (o[st.shape < 0] == 0).all()
    bow = st.shape == st.shape.max()
    assert (o[bow] == 0).all()  # the self-crossing outline keeps its back faces
    tri = st.shape == st.shape.max() - 1
    assert (o[tri] == -1).all() and (o[(st.shape >= 0) & ~bow & ~tri] != 0).all()
    assert (sim._orient[st.segs.shape[0]:] == 1).all()  # mover boxes: counter-clockwise outlines


def test_reset_that_needs_more_uniforms(monkeypatch):
    """A reset that runs out of its first uniforms draws more and gives what a longer buffer gives."""
    from expertnav.core.sim import core

    fixed = {"start": [[6.0, 8.0, 0.0]] * 3}  # a fixed start: the movers avoid it, the goal is drawn around it
    for kw in ({}, fixed):
        monkeypatch.setattr(core, "RESET_UNIFORMS", 256)
        ref = BatchSim("training_arena", 3)
        ref.reset(seeds=[1, 2, 3], **kw)
        monkeypatch.setattr(core, "RESET_UNIFORMS", 5)
        short = BatchSim("training_arena", 3)
        short.reset(seeds=[1, 2, 3], **kw)
        assert np.array_equal(ref.mover_pose, short.mover_pose) and np.array_equal(ref.pose, short.pose)
        assert np.array_equal(ref.goal, short.goal) and np.array_equal(ref.obs, short.obs)


def test_python_fallback_matches_compiled():
    """Without Numba the kernels run as plain Python: same results (compiled: the entries BatchSim
    calls, with the named tuples' fields)."""
    if kernels.numba is None:
        pytest.skip("numba not installed")
    w = parse_world(MIXED)
    a, b = BatchSim(w, 2), BatchSim(w, 2)
    for s in (a, b):
        s.reset(seeds=[4, 5])
    idx = np.arange(2)
    u = np.random.default_rng(3).random((2, 400))
    outs = []
    for sim, compiled in ((a, True), (b, False)):
        obstacles = kernels.Obstacles(sim.segs, sim.seg_h, sim.shape, sim._orient, sim._n_shapes, sim.circles,
                                      sim.circ_h)
        ends = kernels.StartGoal(False, False, np.zeros((2, 2)), np.zeros((2, 2)), 1.0, 4.0)
        out = kernels.Spawned(np.zeros((2, 3)), np.zeros((2, 2)), np.zeros(2, dtype=np.int64))
        lead = (idx, u, np.array([400, 400]), True, True, np.ones(2, dtype=bool))
        if compiled:
            kernels.spawn_entry(*lead, *kernels.flat_fields(sim._spawn_world), *ends, *obstacles, *sim.grids.maps,
                                sim.mover_pose, *out)
        else:
            kernels.spawn.py_func(*lead, sim._spawn_world, ends, obstacles, sim.grids.maps, sim.mover_pose, out)
        outs.append((*out, sim.mover_pose.copy(), sim.segs.copy()))
    for x, y in zip(*outs):
        assert np.array_equal(x, y)
    vw = np.array([[0.5, 0.3], [1.0, -0.4]])
    for sim, compiled in ((a, True), (b, False)):
        tuples = (kernels.Robots(sim.pose, sim.goal, sim.last_cmd, sim.steps, sim._keys, sim._counters),
                  kernels.Obstacles(sim.segs, sim.seg_h, sim.shape, sim._orient, sim._n_shapes, sim.circles,
                                    sim.circ_h),
                  sim.grids.maps,
                  kernels.Lidar(0.3, sim._slopes, kernels.BEAM_COS, kernels.BEAM_SIN, 0.01, sim._table),
                  kernels.StepOutputs(sim.scan, sim.obs, sim._lmin, sim._f_goal, sim._f_coll, sim._f_trunc))
        with np.errstate(over="ignore"):  # the uint64 hashing wraps by design
            if compiled:
                kernels.sense_step_entry(idx, True, vw, 500, *(x for t in tuples for x in t))
            else:
                kernels.sense_step.py_func(idx, True, vw, 500, *tuples)
    np.testing.assert_allclose(a.scan, b.scan, rtol=0, atol=1e-12)
    assert np.array_equal(a.pose, b.pose) and np.array_equal(a._f_coll, b._f_coll)


def test_entries_take_the_named_tuples_fields_in_order():
    """sense_step_entry and spawn_entry: after their leading arguments, one parameter per field of
    the kernel's named tuples (nested ones flattened), named after it (a prefix allowed)."""
    import inspect
    import typing

    def fields(t):
        hints = typing.get_type_hints(t)
        return [f for name in t._fields
                for f in (fields(hints[name]) if issubclass(hints[name], tuple) else [name])]

    def check(entry, n_lead, groups):
        params = list(inspect.signature(entry.py_func).parameters)[n_lead:]
        want = [f for g in groups for f in (fields(g) if isinstance(g, type) else [g])]
        assert len(params) == len(want) and all(p == f or p.endswith("_" + f) for p, f in zip(params, want)), (
            params, want)

    check(kernels.sense_step_entry, 4, [kernels.Robots, kernels.Obstacles, kernels.GridMaps, kernels.Lidar,
                                        kernels.StepOutputs])
    check(kernels.spawn_entry, 6, [kernels.SpawnWorld, kernels.StartGoal, kernels.Obstacles, kernels.GridMaps,
                                   "mover_pose",
                                   kernels.Spawned])
    sim = BatchSim("training_arena", 1)
    sim.reset(seeds=[0])
    assert len(kernels.flat_fields(sim._spawn_world)) == len(fields(kernels.SpawnWorld))


def test_env_commands_and_reward_fast_paths():
    """The envs' executed commands are action_to_command(clip(a)); the default sparse reward's fast
    path gives what calling it gives."""
    import gymnasium as gym

    import expertnav  # noqa: F401
    from expertnav.core.constants import action_to_command
    from expertnav.core.env import NavVectorEnv, sparse_reward
    from expertnav.core.env.nav_env import commands

    rng = np.random.default_rng(0)
    for n in (1, 7):
        for _ in range(200):
            x = rng.uniform(-1.5, 1.5, (n, 2)) * rng.choice([1.0, 1e-20, 1e20], (n, 2))
            x.flat[rng.integers(0, 2 * n)] = rng.choice([np.nan, -0.0, np.inf, -np.inf, 1.0, -1.0])
            x = x.astype(rng.choice([np.float32, np.float64]))
            ref = action_to_command(np.clip(np.asarray(x, dtype=np.float64).reshape(n, 2), -1.0, 1.0))
            got = commands(x if n > 1 else x[0], n)
            assert np.array_equal(ref, got, equal_nan=True) and np.array_equal(np.signbit(ref), np.signbit(got))

    def same_as_sparse(obs, vw, next_obs, goal, collision):
        return sparse_reward(obs, vw, next_obs, goal, collision)

    fast, slow = NavVectorEnv(5), NavVectorEnv(5, reward_fn=same_as_sparse)
    single = [gym.make("expertnav/Nav-v0", world="training_arena").unwrapped for _ in range(2)]
    single[1].reward_fn = same_as_sparse
    fast.reset(seed=3)
    slow.reset(seed=3)
    for e in single:
        e.reset(seed=9)
    seen = set()
    for t in range(200):
        a = rng.uniform(-1, 1, (5, 2)).astype(np.float32)
        ra, rb = fast.step(a), slow.step(a)
        assert np.array_equal(ra[0], rb[0]) and np.array_equal(ra[1], rb[1]) and ra[1].dtype == np.float64
        fa, fb = ra[4].get("final_info"), rb[4].get("final_info")  # why episodes ended, where some did
        assert (fa is None) == (fb is None) and (fa is None or np.array_equal(fa["end"], fb["end"]))
        seen |= set(ra[1].tolist())
        s0, s1 = (e.step(a[0]) for e in single)
        assert s0[1] == s1[1] and type(s0[1]) is float and np.array_equal(s0[0], s1[0])
        for e, s in zip(single, (s0, s1)):
            if s[2] or s[3]:
                e.reset()
    assert -100.0 in seen and 0.0 in seen
