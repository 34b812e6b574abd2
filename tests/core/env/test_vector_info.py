"""The vector env's autoreset info follows gymnasium's SyncVectorEnv SAME_STEP convention exactly
(final_obs / final_info object and masked arrays), and its per-env keys describe the current episode."""

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

from expertnav.core.env import NavEnv, NavVectorEnv
from expertnav.core.env.vector import END_CODES

N = 4


def _sync():
    return gym.vector.SyncVectorEnv([lambda: NavEnv("training_arena") for _ in range(N)],
                                    autoreset_mode=AutoresetMode.SAME_STEP)


def _same_step(ours, ref, a):
    o, r, term, trunc, info = ours.step(a)
    ro, rr, rterm, rtrunc, rinfo = ref.step(a)
    assert np.array_equal(o, ro) and np.array_equal(r, rr)
    assert np.array_equal(term, rterm) and np.array_equal(trunc, rtrunc)
    assert ("final_obs" in info) == ("final_obs" in rinfo) == (term | trunc).any()
    ends = 0
    if "final_obs" in info:
        ends = int((term | trunc).sum())
        assert info["final_obs"].dtype == object and info["final_obs"].shape == (N,)
        assert np.array_equal(info["_final_obs"], rinfo["_final_obs"])
        assert np.array_equal(info["_final_info"], rinfo["_final_info"])
        for k in range(N):
            if rinfo["_final_obs"][k]:
                assert np.array_equal(info["final_obs"][k], rinfo["final_obs"][k])
            else:
                assert info["final_obs"][k] is None and rinfo["final_obs"][k] is None
        fi, rfi = info["final_info"], rinfo["final_info"]
        assert set(fi) == set(rfi)
        for key in ("pose", "l_min", "v", "w", "goal", "_pose", "_l_min", "_v", "_w", "_goal", "_end"):
            assert np.array_equal(fi[key], rfi[key]), key
        assert fi["end"].tolist() == [END_CODES.index(e or "") for e in rfi["end"]]
    for key in ("pose", "l_min", "goal"):  # every env has these, finished or not
        assert rinfo[f"_{key}"].all() and np.array_equal(info[key], rinfo[key]), key
    for key in ("v", "w"):  # the sub-envs' reset info has no v, w: ours is the new episode's 0
        has = rinfo[f"_{key}"]
        assert np.array_equal(info[key][has], rinfo[key][has]) and np.all(info[key][~has] == 0.0)
    assert "end" not in info  # why an episode ended is in final_info only
    return ends


def test_info_matches_sync_vector_env_same_step():
    ours, ref = NavVectorEnv(N), _sync()
    o, info = ours.reset(seed=30)
    ro, rinfo = ref.reset(seed=30)
    assert np.array_equal(o, ro)
    for key in ("pose", "l_min", "goal"):
        assert np.array_equal(info[key], rinfo[key])
    rng = np.random.default_rng(3)
    ends = sum(_same_step(ours, ref, rng.uniform(-1, 1, (N, 2)).astype(np.float32)) for _ in range(150))
    assert np.array_equal(ours.reset()[0], ref.reset()[0])  # unseeded: both continue the streams
    mask = np.array([True, False, False, True])
    assert np.array_equal(ours.reset(options={"reset_mask": mask})[0],
                          ref.reset(options={"reset_mask": mask.copy()})[0])
    ends += sum(_same_step(ours, ref, rng.uniform(-1, 1, (N, 2)).astype(np.float32)) for _ in range(150))
    assert ends >= 3  # autoreset exercised


def test_per_env_info_describes_the_current_episode():
    venv = NavVectorEnv(N)
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    seen = 0
    for _ in range(300):
        obs, _, term, trunc, info = venv.step(rng.uniform(-1, 1, (N, 2)))
        d = info["goal"] - info["pose"][:, :2]
        np.testing.assert_allclose(obs[:, 20], np.hypot(d[:, 0], d[:, 1]), rtol=1e-6)  # obs and info agree
        np.testing.assert_allclose(info["l_min"], obs[:, :20].min(axis=1), atol=1e-6)
        if "final_info" in info:
            fi = info["final_info"]
            for k in np.flatnonzero(term | trunc):
                seen += 1
                fd = fi["goal"][k] - fi["pose"][k, :2]
                assert abs(info["final_obs"][k][20] - np.hypot(*fd)) < 1e-5  # the finished episode's end
                code = fi["end"][k]
                assert (code == 3) == bool(trunc[k]) and (code in (1, 2)) == bool(term[k])
                assert (code == 1) == (info["final_obs"][k][20] < 0.3)  # goal: delta < 0.3 m
                assert info["v"][k] == info["w"][k] == 0.0 and np.all(obs[k, 22:24] == 0.0)
    assert seen > 0


def test_real_next_obs_is_the_dense_next_observation():
    from expertnav.core.env.vector import real_next_obs

    venv = NavVectorEnv(N)
    venv.reset(seed=1)
    rng = np.random.default_rng(1)
    for _ in range(300):
        obs, _, term, trunc, info = venv.step(rng.uniform(-1, 1, (N, 2)))
        real = real_next_obs(obs, info)
        done = term | trunc
        if not done.any():
            assert real is obs
            continue
        assert real.dtype == obs.dtype and real.shape == obs.shape and real is not obs
        assert np.array_equal(real[~done], obs[~done])
        assert np.array_equal(real[done], np.stack(info["final_obs"][done]))
        assert not np.array_equal(real[done], obs[done])  # the reset ones differ from the new obs
        return
    raise AssertionError("no episode ended")
