"""A pluggable reward_fn must return one reward per env: (N,) for the vector env, one for NavEnv."""

import numpy as np
import pytest

from expertnav.core.env import NavEnv, NavVectorEnv


def _returning(value):
    return lambda obs, vw, next_obs, goal, collision: value(obs)


@pytest.mark.parametrize("value", [lambda o: np.zeros((o.shape[0], 1)), lambda o: np.zeros(o.shape[0] + 1),
                                   lambda o: 0.0, lambda o: np.zeros((o.shape[0], 24))])
def test_vector_env_refuses_reward_of_wrong_shape(value):
    env = NavVectorEnv(3, reward_fn=_returning(value))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"reward_fn must return one reward per env, shape \(3,\), got shape"):
        env.step(np.zeros((3, 2)))


@pytest.mark.parametrize("value", [lambda o: np.zeros(2), lambda o: np.zeros((1, 1)), lambda o: np.zeros(0),
                                   lambda o: o])
def test_single_env_refuses_reward_of_wrong_shape(value):
    env = NavEnv("training_arena", reward_fn=_returning(value))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"reward_fn must return one reward .* got shape"):
        env.step(np.zeros(2))


def test_right_shapes_are_accepted():
    env = NavVectorEnv(3, reward_fn=_returning(lambda o: o[:, 20].astype(np.float32)))
    env.reset(seed=0)
    _, r, *_ = env.step(np.zeros((3, 2)))
    assert r.dtype == np.float64 and r.shape == (3,)
    for value in (lambda o: 2.5, lambda o: np.float32(2.5), lambda o: np.array([2.5])):
        single = NavEnv("training_arena", reward_fn=_returning(value))
        single.reset(seed=0)
        _, r, *_ = single.step(np.zeros(2))
        assert type(r) is float and r == 2.5
