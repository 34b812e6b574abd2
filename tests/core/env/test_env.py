import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import expertnav  # noqa: F401  (registers expertnav/Nav-v0)
from expertnav.core.env import NavEnv, NavVectorEnv


def test_check_env_passes():
    env = gym.make("expertnav/Nav-v0", world="training_arena")
    check_env(env.unwrapped, skip_render_check=True)


def test_spaces_and_info():
    env = gym.make("expertnav/Nav-v0", world="training_arena")
    obs, info = env.reset(seed=3)
    assert obs.dtype == np.float32 and obs.shape == (24,)
    assert env.action_space.shape == (2,) and env.action_space.low.min() == -1.0
    obs, r, term, trunc, info = env.step(np.array([1.0, 0.5], dtype=np.float32))
    assert set(info) >= {"pose", "l_min", "v", "w", "end"}
    assert info["v"] == pytest.approx(1.0) and info["w"] == pytest.approx(0.5)
    assert obs[22] == pytest.approx(1.0) and obs[23] == pytest.approx(0.5)  # v_{t-1}, w_{t-1}
    assert info["l_min"] == pytest.approx(float(obs[:20].min()), abs=1e-6)


def test_batched_env_equals_single_envs():
    n, seeds = 4, [21, 22, 23, 24]
    venv = gym.make_vec("expertnav/Nav-v0", num_envs=n, vectorization_mode="vector_entry_point", world="training_arena")
    assert isinstance(venv.unwrapped, NavVectorEnv)
    vobs, _ = venv.reset(seed=seeds)
    singles = [NavEnv("training_arena") for _ in range(n)]
    sobs = np.stack([e.reset(seed=s)[0] for e, s in zip(singles, seeds)])
    assert np.array_equal(vobs, sobs)
    rng = np.random.default_rng(0)
    ends = 0
    for t in range(300):
        a = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        vobs, vr, vterm, vtrunc, vinfo = venv.step(a)
        for k, e in enumerate(singles):
            o, r, term, trunc, info = e.step(a[k])
            assert term == vterm[k] and trunc == vtrunc[k] and r == pytest.approx(vr[k])
            if term or trunc:
                ends += 1
                assert np.array_equal(vinfo["final_obs"][k], o)
                o, _ = e.reset()
            assert np.array_equal(o, vobs[k]), (t, k)
    assert ends > 0  # autoreset was exercised


def test_pluggable_reward():
    calls = []

    def reward(obs, vw, next_obs, goal, collision):
        calls.append(vw.copy())
        return vw[:, 0] * 10.0

    env = NavEnv("training_arena", reward_fn=reward)
    env.reset(seed=0)
    _, r, *_ = env.step(np.array([0.0, 0.0]))
    assert r == pytest.approx(5.0) and calls[0][0, 0] == pytest.approx(0.5)


def test_rgb_array_render():
    env = NavEnv("training_arena", render_mode="rgb_array")
    env.reset(seed=1)
    for _ in range(5):
        env.step(np.array([0.5, 0.0]))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (480, 480, 3)
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 4  # map, robot, rays, goal drawn
    blue = (frame[..., 2] > 200) & (frame[..., 0] < 80)
    assert blue.sum() > 50  # the robot


def test_human_render_window_with_dummy_display(monkeypatch):
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = NavEnv("training_arena", render_mode="human")
    env.reset(seed=0)
    env.step(np.array([0.0, 0.0]))
    assert env._renderer is not None and env._renderer._window is not None
    env.close()


def _headless(monkeypatch):
    for var in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER", "MPLBACKEND"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(sys, "platform", "linux")


def test_check_env_passes_in_human_mode_without_a_display(monkeypatch):
    """Headless, 'human' warns that nothing is shown instead of failing at reset, so Gymnasium's
    own checker passes."""
    from expertnav.core.env.render import NoDisplayWarning

    _headless(monkeypatch)
    env = gym.make("expertnav/Nav-v0", render_mode="human").unwrapped
    with pytest.warns(NoDisplayWarning, match="render_mode='human' has no display"):
        check_env(env)
    env.close()


def test_headless_human_render_warns_once_per_env_and_shows_nothing(monkeypatch):
    from expertnav.core.env.render import NoDisplayWarning

    _headless(monkeypatch)
    env = NavEnv("training_arena", render_mode="human")
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        env.reset(seed=0)
        for _ in range(3):
            env.step(np.array([0.5, 0.0]))
        assert env.render() is None
    assert [w.category for w in rec] == [NoDisplayWarning]
    assert env._renderer._window is None
    env.close()
