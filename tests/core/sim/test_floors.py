"""A new generated floor per env reset (``env.world: generated``): reproducible from the env's
seed, different at every reset, tasks the planner joins, resumable, and trainable."""

import numpy as np
import pytest

from expertnav.core.config import SimConfig
from expertnav.core.geometry import clearance, obstacles_to_primitives
from expertnav.core.planning import GlobalPlanner
from expertnav.core.sim import BatchSim
from expertnav.core.worlds import BuildingParams, WorldError, floors_world, load_world, parse_world

SMALL = BuildingParams(size=(12.0, 10.0))  # small floors keep the tests fast


def _sim(n=3, backend="numba", params=SMALL):
    return BatchSim(floors_world(params), n, SimConfig(backend=backend))


def test_same_seed_same_floors_and_tasks():
    """Two simulators reset with the same seeds draw the same floors (grids) and tasks, reset after
    reset; another seed draws another floor."""
    a, b = _sim(), _sim()
    for s in (a, b):
        s.reset(seeds=[5, 6, 7])
    first, first_blocked = a.floors.seed.copy(), a.grids.maps.blocked[0].copy()
    for _ in range(2):
        assert np.array_equal(a.floors.seed, b.floors.seed)
        assert np.array_equal(a.grids.maps.blocked, b.grids.maps.blocked)
        assert np.array_equal(a.pose, b.pose) and np.array_equal(a.goal, b.goal) and np.array_equal(a.obs, b.obs)
        for s in (a, b):
            s.reset(mask=np.array([True, False, True]))
    c = _sim()
    c.reset(seeds=[8, 6, 7])
    assert c.floors.seed[0] != first[0] and not np.array_equal(c.grids.maps.blocked[0], first_blocked)
    assert np.array_equal(c.floors.seed[1:], first[1:])  # env k's floors follow env k's seed alone


def test_each_reset_draws_a_new_floor():
    """Consecutive resets of an env give different floors; an env not reset keeps its floor."""
    sim = _sim(2)
    sim.reset(seeds=[0, 1])
    seeds, blocked = [sim.floors.seed.copy()], [sim.grids.maps.blocked.copy()]
    for _ in range(3):
        sim.reset(mask=np.array([True, False]))
        seeds.append(sim.floors.seed.copy())
        blocked.append(sim.grids.maps.blocked.copy())
    assert len({int(s[0]) for s in seeds}) == 4 and len({int(s[1]) for s in seeds}) == 1
    for i in range(3):
        assert not np.array_equal(blocked[i][0], blocked[i + 1][0]) and np.array_equal(blocked[i][1], blocked[i + 1][1])


def test_every_task_is_joined_by_the_planner_and_keeps_clearance():
    """For 12 resets of 4 envs: start and goal lie the goal distance apart, with the spawn clearance
    from the floor's obstacles, and a fresh planner on the env's grid joins them."""
    sim = _sim(4)
    sim.reset(seeds=range(4))
    lo, hi = sim.goal_distance
    clear = sim.world.spawn.clearance
    assert hi <= 6.0
    for _ in range(3):
        for k in range(4):
            floor, grid = sim.floor(k), sim.grids.grids[k]
            s, g = sim.pose[k], sim.goal[k]
            assert lo - 1e-9 <= np.hypot(*(g - s[:2])) <= hi + 1e-9
            prims = obstacles_to_primitives(floor.obstacles)
            assert clearance(np.array([s[:2], g]), prims).min() >= clear
            path = GlobalPlanner(grid).plan(s, g)
            assert np.allclose(path[0], s[:2]) and np.allclose(path[-1], g)
            assert sim.floors.tasks[k] is not None and np.allclose(sim.floors.tasks[k].goal, g)
        sim.reset()


def test_the_lidar_sees_the_floor_and_both_backends_agree():
    """The scans are of the env's floor (walls within range), the same on both backends, step after step."""
    a, b = _sim(3, "numpy"), _sim(3, "numba")
    for s in (a, b):
        s.reset(seeds=[1, 2, 3])
    vw = np.random.default_rng(0).uniform([0.0, -1.0], [1.0, 1.0], (30, 3, 2))
    for t in range(30):
        ra, rb = a.step(vw[t]), b.step(vw[t])
        np.testing.assert_allclose(ra.scan, rb.scan, rtol=0, atol=1e-9)
        assert np.array_equal(ra.collision, rb.collision) and (ra.scan < 10.0).any(axis=1).all()
        done = ra.done
        if done.any():
            for s in (a, b):
                s.reset(mask=done)
            assert np.array_equal(a.floors.seed, b.floors.seed)


def test_state_dict_restores_the_floors():
    """A simulator restored from state_dict rebuilds each env's floor and steps as the original."""
    a = _sim(2)
    a.reset(seeds=[3, 4])
    a.step(np.full((2, 2), 0.3))
    st = a.state_dict()
    b = _sim(2)
    b.load_state_dict(st)
    assert np.array_equal(a.grids.maps.blocked, b.grids.maps.blocked)
    for _ in range(5):
        ra, rb = a.step(np.full((2, 2), 0.4)), b.step(np.full((2, 2), 0.4))
        assert np.array_equal(ra.scan, rb.scan)
    a.reset(mask=np.array([True, False]))
    b.reset(mask=np.array([True, False]))
    assert np.array_equal(a.pose, b.pose) and np.array_equal(a.floors.seed, b.floors.seed)


def test_generated_by_name_by_gymnasium_and_in_a_world_file(tmp_path):
    """'generated' is the default floors; a world file's generated: {per_reset: true, ...} sets the
    parameters (a seed refused); gymnasium.make takes world='generated'."""
    import gymnasium as gym

    import expertnav  # noqa: F401

    w = load_world("generated")
    assert w.floors == BuildingParams() and w.obstacles == () and w.size == BuildingParams().size
    f = parse_world({"generated": {"per_reset": True, "size": [12, 10], "clutter_density": 0.0}}, source="f.yaml")
    assert f.floors == BuildingParams(size=(12.0, 10.0), clutter_density=0.0) and f.name == "generated"
    with pytest.raises(WorldError, match=r"generated.seed: a floor per reset is drawn from each env's seed"):
        parse_world({"generated": {"per_reset": True, "seed": 3}}, source="f.yaml")
    with pytest.raises(WorldError, match=r"generated.per_reset: expected true or false"):
        parse_world({"generated": {"per_reset": "yes", "seed": 3}}, source="f.yaml")
    env = gym.make("expertnav/Nav-v0", world="generated")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (24,) and env.unwrapped.sim.floors.seed[0] >= 0
    env.step(env.action_space.sample())
    env.close()


def test_expertnav_train_on_generated_floors(tmp_path, tiny_train):
    """`expertnav train` with env.world a world file of small floors per reset: a tiny budget runs."""
    world = tmp_path / "floors.yaml"
    world.write_text("generated: {per_reset: true, size: [12, 10]}\n")
    done = tiny_train(world)
    assert done["step"] == 200 and done["updates"] > 0


def test_a_vector_env_resumed_from_its_state_continues_on_the_same_floors():
    """The training loop checkpoints NavVectorEnv.state_dict(): restored into a new env (the state
    saved and loaded with torch, as a checkpoint is), it steps and autoresets onto the floors the
    original draws, bit for bit."""
    import io

    import torch

    from expertnav.core.env import NavVectorEnv

    world = floors_world(BuildingParams(size=(10.0, 10.0)))
    a = NavVectorEnv(2, world)
    a.reset(seed=11)
    acts = np.random.default_rng(1).uniform(-1, 1, (120, 2, 2)).astype(np.float32)
    for t in range(20):
        a.step(acts[t])
    buf = io.BytesIO()
    torch.save(a.state_dict(), buf)
    b = NavVectorEnv(2, world)
    b.load_state_dict(torch.load(io.BytesIO(buf.getvalue()), weights_only=False))
    seeds = set()
    for t in range(20, 120):
        oa, *_ = a.step(acts[t])
        ob, *_ = b.step(acts[t])
        assert np.array_equal(oa, ob)
        seeds.update(a.sim.floors.seed.tolist())
    assert np.array_equal(a.sim.floors.seed, b.sim.floors.seed) and len(seeds) > 2  # episodes ended, new floors


def test_training_floors_keep_out_of_the_evaluation_seeds():
    """The buildings suite's floors (seeds from EVAL_FLOOR_SEED0 up) are never drawn for training."""
    from expertnav.core.buildings import EVAL_FLOOR_SEED0
    from expertnav.core.sim.floors import SEED_RANGE

    assert SEED_RANGE <= EVAL_FLOOR_SEED0
