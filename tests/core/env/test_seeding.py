"""Seeding: a seeded reset reseeds each env's own stream, an unseeded one continues it (as
NavEnv.reset() and autoreset do), so env k of a vector env seeded s is a NavEnv seeded s + k."""

import numpy as np
import pytest

from expertnav.core.env import NavEnv, NavVectorEnv


def test_unseeded_reset_after_list_seeds_is_reproducible():
    a, b = NavVectorEnv(3), NavVectorEnv(3)
    assert np.array_equal(a.reset(seed=[1, 2, 3])[0], b.reset(seed=[1, 2, 3])[0])
    oa, ob = a.reset()[0], b.reset()[0]
    assert np.array_equal(oa, ob)
    assert np.array_equal(a.reset()[0], b.reset()[0]) and not np.array_equal(a.reset()[0], oa)  # streams go on


def _steps(venv, singles, rng, n_steps):
    n = venv.num_envs
    for t in range(n_steps):
        a = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        vobs, vr, vterm, vtrunc, _ = venv.step(a)
        for k, e in enumerate(singles):
            o, r, term, trunc, _ = e.step(a[k])
            assert (r, term, trunc) == (vr[k], vterm[k], vtrunc[k])
            if term or trunc:
                o, _ = e.reset()  # continues env k's stream, as the vector env's autoreset does
            assert np.array_equal(o, vobs[k]), (t, k)


def test_env_k_equals_single_env_seeded_s_plus_k_across_unseeded_resets():
    n, s = 3, 40
    venv = NavVectorEnv(n)
    singles = [NavEnv("training_arena") for _ in range(n)]
    rng = np.random.default_rng(1)
    vobs, _ = venv.reset(seed=s)
    assert np.array_equal(vobs, np.stack([e.reset(seed=s + k)[0] for k, e in enumerate(singles)]))
    _steps(venv, singles, rng, 60)
    vobs, _ = venv.reset()
    assert np.array_equal(vobs, np.stack([e.reset()[0] for e in singles]))
    _steps(venv, singles, rng, 60)


def test_seed_list_with_none_entries_continues_those_envs():
    a, b = NavVectorEnv(3), NavVectorEnv(3)
    a.reset(seed=[1, 2, 3])
    b.reset(seed=[1, 2, 3])
    oa, _ = a.reset(seed=[None, 7, None])
    ob, _ = b.reset()
    single = NavEnv("training_arena")
    assert np.array_equal(oa[[0, 2]], ob[[0, 2]]) and np.array_equal(oa[1], single.reset(seed=7)[0])


def test_first_reset_without_seed_draws_seeds_from_np_random():
    fresh = NavVectorEnv(2)
    fresh.np_random = np.random.default_rng(5)
    other = NavVectorEnv(2)
    other.np_random = np.random.default_rng(5)
    assert np.array_equal(fresh.reset(seed=[None, 3])[0], other.reset(seed=[None, 3])[0])
    assert np.array_equal(fresh.reset(seed=[None, 3])[0][1], NavEnv("training_arena").reset(seed=3)[0])


def test_numpy_integer_seeds():
    ref = NavVectorEnv(3)
    obs = ref.reset(seed=3)[0]
    for seed in (np.int64(3), np.uint32(3), [np.int64(3), 4, np.int8(5)], np.array([3, 4, 5]), (3, 4, 5)):
        assert np.array_equal(NavVectorEnv(3).reset(seed=seed)[0], obs), seed
    assert np.array_equal(NavEnv("training_arena").reset(seed=np.int64(4))[0], obs[1])


@pytest.mark.parametrize("seed, match", [(-1, "non-negative integer"), (1.5, "an integer or a sequence"),
                                         ([1, 2], "one per env"), ([1, 2, -3], r"seed\[2\] must be"),
                                         ([1, 2.0, 3], r"seed\[1\] must be"), (True, "non-negative integer")])
def test_bad_seeds_are_refused(seed, match):
    with pytest.raises(ValueError, match=match):
        NavVectorEnv(3).reset(seed=seed)


@pytest.mark.parametrize("n", [0, -2, 2.5, 3.0, "3", True, None])
def test_num_envs_must_be_a_positive_integer(n):
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1"):
        NavVectorEnv(n)


def test_num_envs_numpy_integer_is_accepted():
    assert NavVectorEnv(np.int64(2)).reset(seed=0)[0].shape == (2, 24)
