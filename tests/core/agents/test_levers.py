"""The training levers that are not in the paper (all off by default): behaviour cloning on E's rows
(TD3+BC, with DDPGfD's Q-filter), no target networks, and an annealed share of E in the batch."""

import numpy as np
import pytest
import torch
from torch import nn

from expertnav.core.agents import Actor, AutogradTD3, make_agent
from expertnav.core.config import AgentConfig, ConfigError, MLPNetworkConfig, from_dict
from expertnav.core.replay import FixedBuffer, MixedSampler, ReplayBuffer

from test_td3 import _obs, random_batch

MLP = MLPNetworkConfig(hidden=(32, 32))


@pytest.fixture(autouse=True)
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _expert_batch(rng, n=16, n_e=8, a_e=(0.7, -0.3)):
    """A random batch whose last ``n_e`` rows are the expert's, all acting ``a_e``."""
    b = random_batch(rng, n)
    b["act"][-n_e:] = a_e
    b["extra"] = np.r_[np.zeros(n - n_e, bool), np.ones(n_e, bool)]
    return b


def _expert_gap(agent, batch) -> float:
    e = batch["extra"]
    return float(np.abs(agent.act(batch["obs"][e]) - batch["act"][e]).mean())


def test_levers_are_off_by_default_and_the_paper_networks_keep_the_closed_form():
    cfg = AgentConfig()
    assert cfg.bc_alpha is None and not cfg.bc_q_filter and cfg.target_networks and not cfg.autograd_only()
    # (make_agent gives the default config the closed-form agent: test_autograd.py); a lever the closed form lacks: the plain agent over the same Table 1-2 networks
    bc = make_agent(AgentConfig(bc_alpha=2.5))
    assert isinstance(bc, AutogradTD3) and isinstance(bc.actor, Actor)
    with pytest.raises(ConfigError, match="bc_alpha"):
        from_dict(AgentConfig, {"bc_alpha": -1.0})


def test_levers_off_leave_the_update_as_it_was():
    """Explicitly off equals the default agent update for update (the default is tested against
    the closed form in test_autograd.py)."""
    rng = np.random.default_rng(0)
    batches = [_expert_batch(rng) for _ in range(6)]
    a = make_agent(AgentConfig(network=MLP), seed=3)
    b = make_agent(AgentConfig(network=MLP, bc_alpha=None, bc_q_filter=True, target_networks=True), seed=3)
    for x, y in zip(a.update_many(batches), b.update_many(batches)):
        assert x == y


def test_bc_pulls_the_actor_toward_the_expert_actions():
    rng = np.random.default_rng(1)
    batch = _expert_batch(rng)
    gaps = {}
    for alpha in (None, 0.0):  # 0: cloning alone
        agent = make_agent(AgentConfig(network=MLP, bc_alpha=alpha, actor_lr=3e-3, policy_delay=1), seed=0)
        before = _expert_gap(agent, batch)
        agent.update_many([batch] * 60)
        gaps[alpha] = (before, _expert_gap(agent, batch))
    before, after = gaps[0.0]
    assert after < 0.3 * before  # cloning closes most of the gap
    assert after < gaps[None][1]  # and more than the policy gradient alone does


class _FirstAction(nn.Module):
    """A toy critic Q(s, a) = a_0 (plus a weight so that it trains)."""

    def __init__(self):
        super().__init__()
        self.w = nn.Parameter(torch.ones(()))

    def forward(self, obs, act):
        return self.w * act[:, :1]


def _bc_grad(a_e: float, q_filter: bool) -> torch.Tensor:
    """The gradient of the cloning part of the actor loss (alpha 0) over the actor's weights."""
    torch.manual_seed(0)
    agent = AutogradTD3(Actor(), [_FirstAction(), _FirstAction()], AgentConfig(bc_alpha=0.0, bc_q_filter=q_filter))
    s = torch.as_tensor(_obs(np.random.default_rng(2), 8))
    a = torch.full((8, 2), a_e)
    e = torch.ones(8, 1, dtype=torch.bool)
    pi = agent.actor(s)
    agent.actor.zero_grad()
    agent.bc_actor_loss(s, a, e, pi, agent.critics[0](s, pi)).backward()
    return torch.cat([p.grad.flatten() for p in agent.actor.parameters()])


def test_the_q_filter_clones_only_expert_actions_the_critic_rates_higher():
    # Q = a_0: an expert a_0 of 1 beats every tanh output, one of -1 none of them
    assert _bc_grad(1.0, q_filter=True).abs().sum() > 0
    assert _bc_grad(-1.0, q_filter=True).abs().sum() == 0
    assert _bc_grad(-1.0, q_filter=False).abs().sum() > 0  # without the filter every expert row counts


def test_without_target_networks_the_target_comes_from_the_online_networks():
    rng = np.random.default_rng(4)
    batch = random_batch(rng)
    agent = make_agent(AgentConfig(network=MLP, target_networks=False, policy_noise=0.0), seed=0)
    assert agent.critics_target is agent.critics and agent.actor_target is agent.actor
    with torch.no_grad():
        s2 = torch.as_tensor(batch["next_obs"])
        q2 = torch.stack([c(s2, agent.actor(s2)) for c in agent.critics]).amin(0)[:, 0].numpy()
    y = batch["rew"] + agent.cfg.discount * (1 - batch["done"]) * q2
    info = agent.update(batch)
    assert info["target_q_mean"] == pytest.approx(float(y.mean()), rel=1e-5)
    with_targets = make_agent(AgentConfig(network=MLP, policy_noise=0.0), seed=0)
    for p in with_targets.critics_target.parameters():  # targets that differ from the online critics
        p.data.mul_(0.5)
    assert with_targets.update(batch)["target_q_mean"] != pytest.approx(float(y.mean()), rel=1e-5)


def _sampler(**kw) -> MixedSampler:
    rng = np.random.default_rng(0)
    h, e = ReplayBuffer(100), FixedBuffer.from_arrays(**{k: v for k, v in random_batch(rng, 30).items()})
    h.add(**random_batch(rng, 100))
    return MixedSampler(h, e, h_batch=40, e_batch=2, rng=5, **kw)


def test_the_expert_share_anneals_at_a_constant_batch_size_and_resumes():
    s = _sampler(e_batch_start=10, anneal=4)
    shares = []
    for _ in range(6):
        b = s.sample()
        assert len(b["obs"]) == 42 and b["extra"].sum() == b["extra"][-b["extra"].sum():].sum()
        shares.append(int(b["extra"].sum()))
    assert shares == [s.e_share(k) for k in range(6)] and shares[0] == 10 and shares[-2:] == [2, 2]
    assert all(x >= y for x, y in zip(shares, shares[1:]))
    resumed = _sampler(e_batch_start=10, anneal=4)
    state = s.state_dict()
    resumed.load_state_dict(state)
    nxt, again = s.sample(), resumed.sample()
    assert all(np.array_equal(nxt[k], again[k]) for k in nxt)


def test_without_annealing_the_batches_are_the_paper_mix():
    off, plain = _sampler(), _sampler(e_batch_start=None, anneal=100)
    for _ in range(3):
        x, y = off.sample(), plain.sample()
        assert all(np.array_equal(x[k], y[k]) for k in x) and x["extra"].sum() == 2
