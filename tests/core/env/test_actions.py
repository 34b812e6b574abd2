"""Actions: out-of-range finite ones are clipped, non-finite ones are refused before the sim steps."""

import numpy as np
import pytest

from expertnav.core.env import NavEnv, NavVectorEnv


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_single_env_refuses_non_finite_action(bad):
    env = NavEnv("training_arena")
    env.reset(seed=0)
    env.step(np.array([0.2, 0.1]))
    pose, steps = env.sim.pose.copy(), env.sim.steps.copy()
    with pytest.raises(ValueError, match="must be finite"):
        env.step(np.array([0.0, bad]))
    assert np.array_equal(env.sim.pose, pose) and np.array_equal(env.sim.steps, steps)  # nothing stepped
    _, _, _, _, info = env.step(np.array([5.0, -7.0]))  # finite out-of-range: clipped, as before
    assert info["v"] == 1.0 and info["w"] == -1.0 and np.isfinite(info["pose"]).all()


@pytest.mark.parametrize("n", [1, 4])
def test_vector_env_refuses_non_finite_actions_naming_rows(n):
    env = NavVectorEnv(n)
    env.reset(seed=0)
    a = np.zeros((n, 2), dtype=np.float32)
    rows = [0] if n == 1 else [1, 3]
    a[rows[0], 0] = np.nan
    a[rows[-1], 1] = np.inf
    pose, steps = env.sim.pose.copy(), env.sim.steps.copy()
    with pytest.raises(ValueError, match=rf"must be finite; env rows? {rows if n > 1 else 0}".replace("[", r"\[")):
        env.step(a)
    assert np.array_equal(env.sim.pose, pose) and np.array_equal(env.sim.steps, steps)
    obs, *_ = env.step(np.full((n, 2), 3.0))  # finite out-of-range: clipped
    assert np.all(obs[:, 22] == 1.0) and np.all(obs[:, 23] == 1.0) and np.isfinite(env.sim.pose).all()
