"""reset() options: unknown keys and bad start / goal values are refused before anything changes."""

import numpy as np
import pytest

from expertnav.core.env import NavEnv, NavVectorEnv
from expertnav.core.sim import BatchSim


def _state(sim: BatchSim):
    return (sim.pose.copy(), sim.goal.copy(), sim.obs.copy(), sim.steps.copy(), sim._counters.copy())


def _same(a, b) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(a, b))


BAD = [
    ({"Start": [1.0, 1.0, 0.0]}, "not known"),  # a typo is refused, not ignored
    ({"goal": [np.nan, 1.0]}, "finite"),
    ({"start": [1.0, 1.0, np.inf]}, "finite"),
    ({"goal": [1.0, 2.0, 3.0]}, "row"),
    ({"start": "here"}, "numbers"),
]


@pytest.mark.parametrize("options, match", BAD)
def test_single_env_refuses_bad_options_and_keeps_its_stream(options, match):
    env, ref = NavEnv(), NavEnv()
    env.reset(seed=3)
    ref.reset(seed=3)
    before = _state(env.sim)
    with pytest.raises(ValueError, match=match):
        env.reset(seed=99, options=options)  # the seed must not be taken either
    assert _same(before, _state(env.sim))
    # the next plain reset continues the same stream as an env that never saw the bad call
    assert np.array_equal(env.reset()[0], ref.reset()[0])


@pytest.mark.parametrize("options, match", [
    ({"Start": np.ones((3, 3))}, "not known"),
    ({"goal": [[1.0, 1.0], [np.nan, 1.0], [2.0, 2.0]]}, "finite"),
    ({"reset_mask": np.array([True, False, True]), "start": [[1.0, 1.0, 0.0], [1.0, 1.0, np.inf]]}, "finite"),
    ({"reset_mask": np.array([True, False, True]), "goal": np.zeros((2, 3))}, "2 row"),
    ({"goal": np.zeros((3, 3))}, "3 row"),
    ({"goal": [1.0, 2.0]}, "3 row"),
    ({"start": "here"}, "numbers"),
])
def test_vector_env_refuses_bad_options_and_keeps_its_streams(options, match):
    venv, ref = NavVectorEnv(num_envs=3), NavVectorEnv(num_envs=3)
    venv.reset(seed=5)
    ref.reset(seed=5)
    before = _state(venv.sim)
    with pytest.raises(ValueError, match=match):
        venv.reset(seed=[7, 8, 9], options=options)
    assert _same(before, _state(venv.sim))
    assert np.array_equal(venv.reset()[0], ref.reset()[0])


def test_good_options_still_fix_start_and_goal():
    env = NavEnv()
    _, info = env.reset(seed=0, options={"start": np.array([1.0, 1.0, 0.5]), "goal": (4.0, 4.0)})
    assert np.allclose(info["pose"], [1.0, 1.0, 0.5]) and np.allclose(info["goal"], [4.0, 4.0])
    venv = NavVectorEnv(num_envs=3)
    venv.reset(seed=0)
    mask = np.array([True, False, True])
    _, info = venv.reset(options={"reset_mask": mask, "goal": [[2.0, 2.0], [3.0, 3.0]]})
    assert np.allclose(info["goal"][mask], [[2.0, 2.0], [3.0, 3.0]])


def test_batch_sim_refuses_non_finite_goal_before_reseeding():
    sim = BatchSim("training_arena", 2)
    sim.reset(seeds=[1, 2])
    before = _state(sim)
    with pytest.raises(ValueError, match="finite"):
        sim.reset(seeds=[3, 4], goal=[[1.0, 1.0], [np.nan, 0.0]])
    assert _same(before, _state(sim))


def test_far_goal_stays_inside_the_observation_space():
    env = NavEnv()
    # a start too: a goal alone gets a start within the goal distance of it, and none is free 500 m away
    obs, _ = env.reset(seed=0, options={"start": [1.0, 1.0, 0.0], "goal": [500.0, 0.0]})
    assert obs[20] > 100.0
    assert env.observation_space.contains(obs)
