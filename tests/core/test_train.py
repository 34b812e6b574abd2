"""The core training loop on its own: a core Config, a reward and an extra batch source plugged in
by code, with no part of the paper's method."""

import numpy as np

from expertnav.core.checkpoint import load_actor
from expertnav.core.config import load_config
from expertnav.core.env import sparse_reward
from expertnav.core.replay import FixedBuffer
from expertnav.core.train import Plugins, Trainer, train


def _cfg(**train_kw):
    t = {"steps": 300, "warmup_steps": 100, "log_every": 100, "checkpoint_every": 0, "eval_episodes": 3,
         "select_best": False}
    t.update(train_kw)
    return load_config(None, {"env": {"num_envs": 2}, "buffer": {"capacity": 2000, "h_batch": 6},
                              "train": t})


def _fixed(n=16, reward=5.0):
    rng = np.random.default_rng(0)
    obs = rng.uniform(0.5, 5.0, (n, 24)).astype(np.float32)
    return FixedBuffer.from_arrays(obs, rng.uniform(-1, 1, (n, 2)), np.full(n, reward), obs, np.zeros(n))


def test_core_config_has_no_method_sections():
    cfg = _cfg()
    assert not hasattr(cfg, "reward") and not hasattr(cfg.buffer, "e_batch")


def test_trains_with_the_default_sparse_reward(tmp_path):
    summary = train(_cfg(), tmp_path / "run", progress=False)
    assert summary["step"] == 300 and summary["updates"] > 0
    _, meta = load_actor(tmp_path / "run")
    assert meta["method"] is None  # nothing plugged in, nothing stored


def test_plugins_reach_the_env_the_batch_and_the_checkpoint(tmp_path):
    calls = []

    def reward(obs, vw, next_obs, goal, collision):
        calls.append(obs.shape[0])
        return sparse_reward(obs, vw, next_obs, goal, collision) - 1.0

    extra = _fixed(reward=5.0)
    plugins = Plugins(reward_fn=reward, extra=extra, extra_batch=2, metadata={"name": "probe", "k": [1, 2]})
    t = Trainer(_cfg(), tmp_path / "run", plugins, progress=False)
    t.run(200)
    batch = t.sampler.sample()
    assert calls and set(calls) == {2}  # the env asked the plugged reward for each step of both envs
    assert batch["obs"].shape == (8, 24) and batch["extra"].tolist() == [False] * 6 + [True] * 2
    assert np.all(batch["rew"][6:] == 5.0)  # the extra rows come from the fixed buffer
    assert np.all(t.H.arrays()["rew"] <= 100.0 - 1.0)  # H holds the plugged reward (-1 per step)
    assert np.any(t.H.arrays()["rew"] == -1.0)
    _, meta = load_actor(tmp_path / "run")
    assert meta["method"] == {"name": "probe", "k": [1.0, 2.0]}


def test_plugins_may_be_a_function_of_the_config(tmp_path):
    seen = []

    def make(cfg):
        seen.append(cfg.train.seed)
        return Plugins()

    train(_cfg(seed=3, steps=120), tmp_path / "run", make, progress=False)
    assert seen == [3]  # called once, with the run's config


def _mix_cfg(tmp_path, **train_kw):
    """Two envs: one in the arena, one on a new small generated floor per reset."""
    floors = tmp_path / "floors.yaml"
    floors.write_text("name: small_floors\ngenerated: {per_reset: true, size: [10, 10]}\n")
    t = {"steps": 160, "warmup_steps": 40, "log_every": 40, "checkpoint_every": 80, "eval_episodes": 2,
         "select_best": False, "curriculum_steps": 120, "updates_per_step": 0.25}
    t.update(train_kw)
    return load_config(None, {"env": {"num_envs": 2, "worlds": {"training_arena": 1, str(floors): 1},
                                      "sim": {"max_steps": 40}},
                              "buffer": {"capacity": 2000, "h_batch": 6}, "train": t})


def test_trains_on_a_mix_of_worlds_and_resumes_exactly(tmp_path):
    import torch

    cfg = _mix_cfg(tmp_path)
    full = Trainer(cfg, tmp_path / "full", progress=False)
    summary = full.run()
    assert summary["step"] == 160 and summary["updates"] > 0
    assert full.episodes > 0 and (full.env.parts[1].sim.floors.seed >= 0).all()
    part = Trainer(cfg, tmp_path / "part", progress=False)
    part.run(total_steps=80)  # stands in for a run killed after its checkpoint at step 80
    # midway through the curriculum both worlds draw their goals from its narrower range
    arena, floors = (tuple(p.goal_distance) for p in part.env.parts)
    assert arena == floors and arena[1] < part.final_goal_distance[1]
    resumed = Trainer(cfg, tmp_path / "part", progress=False)
    assert resumed.load() and resumed.step == 80
    resumed.run()
    flat = lambda m: torch.cat([p.detach().flatten() for p in m.parameters()])  # noqa: E731
    assert torch.equal(flat(resumed.agent.actor), flat(full.agent.actor))
    assert np.array_equal(resumed.obs, full.obs)
    assert np.array_equal(resumed.env.parts[1].sim.floors.seed, full.env.parts[1].sim.floors.seed)
