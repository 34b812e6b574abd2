"""The stall diagnosis: the stall rule, the reward and critic values it reports, a run end to end."""

import numpy as np
import pytest
import torch
import yaml

from expertnav.core.agents import make_agent
from expertnav.core.config import to_dict
from expertnav.experiments.stalls import (STAND, STRAIGHT, critic_q, diagnose_stalls, format_stalls, stalled_steps,
                                          state_report)
from expertnav.method.config import Config
from expertnav.method.rewards import make_reward


def test_only_long_slow_runs_of_live_steps_are_stalls():
    t, n = 60, 3
    vw = np.full((t, n, 2), 0.4)
    vw[5:30, 0, 0] = 0.0  # 25 slow steps: a stall
    vw[10:25, 1, 0] = 0.0  # 15: too short
    vw[40:60, 2, 0] = 0.0  # 20 slow steps, but the episode ended after step 49
    alive = np.ones((t, n), dtype=bool)
    alive[50:, 2] = False
    s = stalled_steps(vw, alive)
    assert s[:, 0].sum() == 25 and s[5, 0] and s[29, 0] and not s[4, 0] and not s[30, 0]
    assert not s[:, 1].any() and not s[:, 2].any()


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A run folder as the trainer leaves it, with an untrained agent: config.yaml and checkpoints/state.pt."""
    root = tmp_path_factory.mktemp("stalls")
    cfg = Config()
    agent = make_agent(cfg.agent, seed=0)
    (root / "checkpoints").mkdir()
    (root / "config.yaml").write_text(yaml.safe_dump(to_dict(cfg)))
    torch.save({"agent": agent.state_dict(), "step": 123, "config": to_dict(cfg)}, root / "checkpoints" / "state.pt")
    return root, cfg, agent


def test_state_report_values_standing_and_the_critic(run):
    _, cfg, agent = run
    rng = np.random.default_rng(0)
    obs = np.concatenate([rng.uniform(0.3, 5.0, (64, 20)), rng.uniform(0.5, 6.0, (64, 1)),
                          rng.uniform(-3.0, 3.0, (64, 1)), rng.uniform(-1.0, 1.0, (64, 2))], axis=1)
    reward = make_reward("expert")
    stand = np.tile(STAND, (64, 1))
    rep = state_report(agent, reward, obs, stand, gamma=0.99)
    r_stand = reward(obs, np.zeros((64, 2)), obs, np.zeros(64, bool), np.zeros(64, bool))
    assert rep["r_stand"]["mean"] == pytest.approx(r_stand.mean())
    assert rep["standing_forever"]["mean"] == pytest.approx(r_stand.mean() / 0.01)
    assert rep["r_policy"] == rep["r_stand"] and rep["q_policy"] == rep["q_stand"]  # the policy here stands
    q_straight = critic_q(agent, obs, np.tile(STRAIGHT, (64, 1)))
    assert rep["q_straight"]["mean"] == pytest.approx(q_straight.mean()) and np.isfinite(q_straight).all()
    assert rep["q_straight"] != rep["q_stand"]  # the critic tells the actions apart


def test_diagnosis_of_a_run_accounts_for_every_episode(run):
    root, _, _ = run
    rep = diagnose_stalls(root, episodes=4, scenarios=False)
    assert rep["step"] == 123 and rep["reward"] == "expert"
    (w,) = rep["worlds"]
    assert w["world"] == "training_arena" and sum(w["ends"].values()) == 4
    assert 0 <= w["timeouts_with_stall"] <= w["ends"]["timeout"]
    assert 0.0 <= w["stalled_share_of_steps"] <= 1.0
    assert "stalls of" in format_stalls(rep)


def test_a_run_without_resume_state_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="state.pt"):
        diagnose_stalls(tmp_path, episodes=1)


def test_a_moved_run_falls_back_to_the_coefficients_its_checkpoint_stores(tmp_path):
    from expertnav.core.checkpoint import save_policy_checkpoint
    from expertnav.experiments.stalls import run_reward

    cfg = Config()
    cfg.reward.coefficients = str(tmp_path / "elsewhere" / "coefficients.yaml")  # not there any more
    stored = {"o_v": 0.3, "o_w": 0.2, "phi_v": 0.1, "phi_w": 0.9}
    agent = make_agent(cfg.agent, seed=0)
    (tmp_path / "checkpoints").mkdir()
    save_policy_checkpoint(tmp_path / "checkpoints" / "latest.pt", agent.actor, to_dict(cfg), {"coefficients": stored})
    rng = np.random.default_rng(1)
    obs = np.concatenate([rng.uniform(0.3, 5.0, (32, 20)), rng.uniform(0.5, 6.0, (32, 1)),
                          rng.uniform(-3.0, 3.0, (32, 1)), rng.uniform(-1.0, 1.0, (32, 2))], axis=1)
    vw, no = rng.uniform(-1, 1, (32, 2)), np.zeros(32, bool)
    got = run_reward(cfg, tmp_path)(obs, vw, obs, no, no)
    np.testing.assert_allclose(got, make_reward("expert", stored)(obs, vw, obs, no, no))
    assert not np.allclose(got, make_reward("expert")(obs, vw, obs, no, no))  # not Table 3's
    save_policy_checkpoint(tmp_path / "checkpoints" / "latest.pt", agent.actor, to_dict(cfg), {"coefficients": None})
    with pytest.raises(FileNotFoundError, match="stores no coefficients"):
        run_reward(cfg, tmp_path)
