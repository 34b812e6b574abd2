"""Registration: max_episode_steps=500 (the simulator's truncation), and make_vec's
max_episode_steps reaches the vector env's simulator."""

import gymnasium as gym
import numpy as np
import pytest

import expertnav  # noqa: F401  (registers expertnav/Nav-v0)
from expertnav.core.config import SimConfig
from expertnav.core.env import ENV_ID, NavVectorEnv

SPIN = np.array([-1.0, 1.0], dtype=np.float32)  # v = 0, w = 1: turns in place, never reaches or hits anything


def _truncation_step(env, limit):
    env.reset(seed=0)
    for t in range(1, limit + 2):
        _, _, term, trunc, _ = env.step(SPIN)
        assert not term
        if trunc:
            return t
    return None


@pytest.mark.parametrize("kw, steps", [({}, 500), ({"max_episode_steps": 50}, 50)])
def test_make_truncates_at_max_episode_steps(kw, steps):
    env = gym.make(ENV_ID, **kw)
    assert env.spec.max_episode_steps == steps
    assert _truncation_step(env, steps) == steps


def test_time_aware_observation_wrapper_works():
    env = gym.wrappers.TimeAwareObservation(gym.make(ENV_ID))
    obs, _ = env.reset(seed=0)
    assert obs.shape == (25,) and obs[-1] == 0
    obs, *_ = env.step(SPIN)
    assert obs[-1] == 1


@pytest.mark.parametrize("kw, steps", [({}, 500), ({"max_episode_steps": 50}, 50),
                                       ({"max_episode_steps": 30, "max_steps": 30}, 30),
                                       ({"max_episode_steps": 40, "sim_config": SimConfig(max_steps=40)}, 40)])
def test_make_vec_vector_entry_point_max_episode_steps(kw, steps):
    venv = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", **kw)
    assert venv.unwrapped.sim.cfg.max_steps == steps and venv.spec.max_episode_steps == steps
    venv.reset(seed=0)
    for t in range(1, steps + 1):
        _, _, term, trunc, info = venv.step(np.tile(SPIN, (3, 1)))
        assert not term.any() and trunc.all() == (t == steps) and (trunc.any() == (t == steps))


@pytest.mark.parametrize("kw", [{"max_steps": 1000}, {"sim_config": SimConfig(max_steps=1000)},
                                {"max_episode_steps": 50, "max_steps": 60}])
def test_make_vec_refuses_disagreeing_lengths(kw):
    with pytest.raises(ValueError, match="max_episode_steps=.* and max_steps=.* disagree"):
        gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", **kw)


@pytest.mark.parametrize("m", [0, -1, 2.5])
def test_bad_max_episode_steps_are_refused(m):
    with pytest.raises(ValueError, match="max_episode_steps must be an integer >= 1"):
        NavVectorEnv(2, max_episode_steps=m)


def test_registered_length_is_the_simulators():
    assert gym.spec(ENV_ID).max_episode_steps == SimConfig().max_steps


def test_import_expertnav_registers_without_importing_gymnasium_or_the_env():
    """``import expertnav`` loads neither Gymnasium nor the env (the robot runtime imports the
    package); a later ``import gymnasium`` has the env registered, and make builds it."""
    import subprocess
    import sys
    from pathlib import Path

    code = ("import sys, expertnav\n"
            "assert not [m for m in sys.modules if m == 'gymnasium' or m.startswith(('expertnav.core.env', "
            "'expertnav.core.sim', 'gymnasium.', 'numba'))], sorted(sys.modules)\n"
            "import gymnasium\n"
            "assert 'expertnav.core.env' not in sys.modules\n"
            "env = gymnasium.make('expertnav/Nav-v0')\n"
            "obs, _ = env.reset(seed=0)\n"
            "assert obs.shape == (24,) and env.spec.max_episode_steps == 500\n"
            "assert type(gymnasium.__spec__.loader).__name__ != '_RegisterAfterImport'\n"
            "assert not [f for f in sys.meta_path if type(f).__name__ == '_RegisterAfterImport']\n")
    repo = str(Path(__file__).resolve().parents[3])
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={"PYTHONPATH": repo, "PATH": "/usr/bin:/bin"}, cwd=repo)
    assert out.returncode == 0, out.stderr
