"""step() before reset() is refused (gymnasium's ResetNeeded), and a restored state counts as reset."""

import numpy as np
import pytest
from gymnasium.error import ResetNeeded

from expertnav.core.env import NavEnv, NavVectorEnv


def test_single_env_step_before_reset_raises():
    env = NavEnv("training_arena")
    with pytest.raises(ResetNeeded, match=r"Cannot call env.step\(\) before calling env.reset\(\)"):
        env.step(np.zeros(2))
    env.reset(seed=0)
    _, r, term, _, _ = env.step(np.zeros(2))
    assert r == 0.0 and not term


def test_vector_env_step_before_reset_raises():
    env = NavVectorEnv(3)
    with pytest.raises(ResetNeeded, match=r"before calling env.reset\(\) \(envs \[0, 1, 2\] were never reset\)"):
        env.step(np.zeros((3, 2)))
    env.reset(seed=0)
    _, r, term, _, _ = env.step(np.zeros((3, 2)))
    assert np.all(r == 0.0) and not term.any()


@pytest.mark.parametrize("make", [lambda: NavEnv("training_arena"), lambda: NavVectorEnv(2)])
def test_restored_state_steps_on_like_the_original(make):
    a, b = make(), make()
    a.reset(seed=5)
    for _ in range(3):
        a.step(np.full(a.action_space.shape, 0.3))
    b.load_state_dict(a.state_dict())  # no reset() on b: the restored state is a started episode
    act = np.full(a.action_space.shape, -0.2)
    ra, rb = a.step(act), b.step(act)
    assert np.array_equal(ra[0], rb[0]) and np.array_equal(ra[1], rb[1])
    assert np.array_equal(a.reset()[0], b.reset()[0])  # the unseeded reset continues the restored stream
