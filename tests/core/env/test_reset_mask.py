"""options["reset_mask"] (gymnasium >= 1.1): only the masked envs reset; all N observations return."""

import numpy as np
import pytest

from expertnav.core.env import NavEnv, NavVectorEnv


def _pair(n=3, seed=10):
    venv = NavVectorEnv(n)
    singles = [NavEnv("training_arena") for _ in range(n)]
    venv.reset(seed=seed)
    for k, e in enumerate(singles):
        e.reset(seed=seed + k)
    return venv, singles


def _step_all(venv, singles, a):
    vobs, *_ = venv.step(a)
    for k, e in enumerate(singles):
        o, _, term, trunc, _ = e.step(a[k])
        if term or trunc:
            o, _ = e.reset()
        assert np.array_equal(o, vobs[k]), k
    return vobs


def test_reset_mask_resets_only_the_masked_envs():
    venv, singles = _pair()
    rng = np.random.default_rng(0)
    for _ in range(5):
        last = _step_all(venv, singles, rng.uniform(-0.5, 0.5, (3, 2)))
    steps = venv.sim.steps.copy()
    mask = np.array([True, False, True])
    obs, info = venv.reset(options={"reset_mask": mask})
    assert obs.shape == (3, 24) and np.array_equal(obs[1], last[1]) and venv.sim.steps[1] == steps[1]
    assert np.array_equal(venv.sim.steps[mask], [0, 0])
    for k in (0, 2):
        assert np.array_equal(obs[k], singles[k].reset()[0])  # the masked envs continue their streams
    assert np.array_equal(info["pose"], venv.sim.pose) and info["l_min"].shape == (3,)
    for _ in range(30):
        _step_all(venv, singles, rng.uniform(-1, 1, (3, 2)))


def test_reset_mask_with_seeds_uses_only_the_masked_seeds():
    venv, singles = _pair()
    before = venv.sim.obs.copy()
    mask = np.array([False, True, False])
    obs, _ = venv.reset(seed=[99, 5, 98], options={"reset_mask": mask})
    single = NavEnv("training_arena")
    assert np.array_equal(obs[1], single.reset(seed=5)[0])
    assert np.array_equal(obs[[0, 2]], before[[0, 2]])  # seeds 99 and 98 unused: envs 0 and 2 not reset
    obs, _ = venv.reset(seed=20, options={"reset_mask": mask})  # an int: env k gets 20 + k
    assert np.array_equal(obs[1], single.reset(seed=21)[0])
    obs, _ = venv.reset()  # envs 0 and 2 continue the streams seeded 10 and 12
    assert np.array_equal(obs[[0, 2]], [singles[0].reset()[0], singles[2].reset()[0]])


@pytest.mark.parametrize("all_rows", [False, True])
def test_reset_mask_with_start_and_goal(all_rows):
    venv, _ = _pair()
    mask = np.array([True, False, True])
    start = np.array([[2.0, 2.0, 0.5], [9.9, 9.9, 0.0], [3.0, 2.0, -0.5]])
    goal = np.array([[4.0, 4.0], [9.9, 9.9], [5.0, 3.0]])
    before = venv.sim.pose[1].copy()
    venv.reset(options={"reset_mask": mask, "start": start if all_rows else start[mask],
                        "goal": goal if all_rows else goal[mask]})
    assert np.array_equal(venv.sim.pose[mask], start[mask]) and np.array_equal(venv.sim.goal[mask], goal[mask])
    assert np.array_equal(venv.sim.pose[1], before)


@pytest.mark.parametrize("mask, err, match", [
    ([True, False, True], TypeError, "must be a numpy array"),
    (np.array([True, False]), ValueError, r"must have shape \(3,\)"),
    (np.array([1, 0, 1]), TypeError, "dtype=np.bool_"),
    (np.zeros(3, dtype=bool), ValueError, "at least one env"),
])
def test_bad_reset_masks_are_refused(mask, err, match):
    venv, _ = _pair()
    with pytest.raises(err, match=match):
        venv.reset(options={"reset_mask": mask})


def test_masked_reset_of_a_fresh_env_leaves_the_others_unready():
    from gymnasium.error import ResetNeeded

    venv = NavVectorEnv(3)
    venv.reset(seed=[1, 2, 3], options={"reset_mask": np.array([True, True, False])})
    with pytest.raises(ResetNeeded, match=r"envs \[2\] were never reset"):
        venv.step(np.zeros((3, 2)))
    venv.reset(seed=[None, None, 3], options={"reset_mask": np.array([False, False, True])})
    ref = NavVectorEnv(3)
    assert np.array_equal(venv.step(np.zeros((3, 2)))[0], (ref.reset(seed=1), ref.step(np.zeros((3, 2))))[1][0])
