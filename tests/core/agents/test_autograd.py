"""The plain autograd TD3 / DDPG: the closed-form agent's update for the paper's networks, any
other networks (MLP, LayerNorm) through ``agent.network``, and the closed-form agent's API."""

import copy

import numpy as np
import pytest
import torch

from expertnav.core.agents import (DDPG, TD3, Actor, AutogradDDPG, AutogradTD3, Critic, MLPActor, MLPCritic,
                                   make_actor, make_agent, make_critic)
from expertnav.core.config import AgentConfig, MLPNetworkConfig

from test_td3 import B, TARGET, _obs, _tensors, bandit_batch, random_batch

MLP = MLPNetworkConfig(hidden=(64, 48), layer_norm=True)
PLAIN = {"td3": AutogradTD3, "ddpg": AutogradDDPG}


@pytest.fixture(autouse=True)
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _mlp(**kw) -> AgentConfig:
    return AgentConfig(network=MLP, **kw)


# ------------------------------------------------------------------ the same update as the fast path
def _plain_copy(fast):
    """The plain agent over the paper's networks, starting from ``fast``'s weights, targets and
    smoothing-noise stream."""
    n = fast.n_critics
    plain = PLAIN[fast.algo](Actor(), [Critic() for _ in range(n)], fast.cfg)
    plain.actor.load_state_dict(fast.actor.state_dict())
    plain.actor_target.load_state_dict(fast.actor_target.state_dict())
    for k in range(n):
        plain.critics[k].load_state_dict(fast.critic.member(k).state_dict())
        plain.critics_target[k].load_state_dict(fast.critic_target.member(k).state_dict())
    plain.noise_rng.set_state(fast.noise_rng.get_state())
    return plain


def _flat(module) -> torch.Tensor:
    return torch.cat([v.flatten() for v in module.state_dict().values()])


def _networks(agent) -> dict:
    """Every network of an agent by name, as plain modules (the fast agent's critics as copies)."""
    n, fast = agent.n_critics, isinstance(agent, (TD3, DDPG))
    critic, target = (agent.critic.member, agent.critic_target.member) if fast else \
        (agent.critics.__getitem__, agent.critics_target.__getitem__)
    return {"actor": agent.actor, "actor_target": agent.actor_target,
            **{f"critic {k}": critic(k) for k in range(n)}, **{f"critic_target {k}": target(k) for k in range(n)}}


@pytest.mark.parametrize("algo", ["td3", "ddpg"])
def test_the_closed_form_agent_computes_the_plain_update(algo):
    """Same start, same batches (every other one with n-step horizons): after each of 8 updates the
    stats agree to 1e-4 relative; at the end every network (weights and targets) agrees to 1e-5
    of its norm, and both give the same Q values and actions to 1e-5.

    Float32 rounding differs between the two (other summation orders), and Adam turns rounding
    differences of gradient entries near zero into weight differences of up to ~lr in those few
    entries, which a ReLU unit near its kink can then carry on: hence norms over whole networks
    and a short run, not an elementwise bound."""
    cfg = AgentConfig(algo=algo, tau=0.1, parallel_threads=1)  # a large tau, so that target errors show
    fast = make_agent(cfg, 0)
    plain = _plain_copy(fast)
    start = {what: _flat(m) for what, m in _networks(fast).items()}
    rng = np.random.default_rng(2)
    for u in range(8):
        batch = random_batch(rng)
        if u % 2:
            batch["horizon"] = rng.integers(1, 6, B).astype(np.float32)
        a, b = fast.update(batch), plain.update(batch)
        assert a.keys() == b.keys() and (a["actor_loss"] is None) == (b["actor_loss"] is None)
        for k in a:
            if a[k] is not None:
                assert b[k] == pytest.approx(a[k], rel=1e-4, abs=1e-6), (u, k)
    assert fast.updates == plain.updates == 8
    ours = _networks(plain)
    for what, f in _networks(fast).items():
        err = (_flat(f) - _flat(ours[what])).norm().item()
        assert err <= 1e-5 * _flat(f).norm().item(), (what, err)
        assert not torch.equal(_flat(f), start[what]), what  # it trained
    probe = random_batch(np.random.default_rng(99))
    obs, act = torch.from_numpy(probe["obs"]), torch.from_numpy(probe["act"])
    with torch.no_grad():
        for k in range(fast.n_critics):
            q_fast = fast.critic(obs, act)[k]
            assert torch.allclose(plain.critics[k](obs, act)[:, 0], q_fast, rtol=0, atol=1e-5), k
        assert torch.allclose(plain.actor(obs), fast.actor(obs), rtol=0, atol=1e-5)


# ------------------------------------------------------------------ agent.network picks the agent
def test_make_agent_picks_the_agent_by_network():
    assert type(make_agent(AgentConfig(), 0)) is TD3
    assert type(make_agent(AgentConfig(algo="ddpg"), 0)) is DDPG
    td3, ddpg = make_agent(_mlp(), 0), make_agent(_mlp(algo="ddpg"), 0)
    assert type(td3) is AutogradTD3 and len(td3.critics) == 2 and td3.policy_delay == 2
    assert type(ddpg) is AutogradDDPG and len(ddpg.critics) == 1 and ddpg.policy_delay == 1
    with pytest.raises(ValueError, match="unknown agent algo"):
        make_agent(_mlp(algo="sac"), 0)
    with pytest.raises(ValueError, match="takes 2 critic"):
        AutogradTD3(Actor(), [Critic()], AgentConfig())
    # the seed fixes the initial weights; the twin critics are initialised independently
    a, b, c = (make_agent(_mlp(), s) for s in (3, 3, 4))
    assert torch.equal(_flat(a.actor), _flat(b.actor)) and not torch.equal(_flat(a.actor), _flat(c.actor))
    assert not torch.equal(_flat(a.critics[0]), _flat(a.critics[1]))
    assert torch.equal(_flat(a.critics_target), _flat(a.critics))  # targets start as the networks


def test_mlp_networks_follow_the_config():
    actor, critic = make_actor(_mlp()), make_critic(_mlp())
    assert isinstance(actor, MLPActor) and isinstance(critic, MLPCritic)
    assert isinstance(make_actor(AgentConfig()), Actor) and isinstance(make_critic(AgentConfig()), Critic)
    linears = [m for m in actor.net if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(24, 64), (64, 48), (48, 2)]
    assert [type(m).__name__ for m in actor.net] == ["Linear", "LayerNorm", "ReLU", "Linear", "LayerNorm", "ReLU",
                                                     "Linear"]
    assert critic.net[0].in_features == 26 and critic.net[-1].out_features == 1  # concat(obs, a) -> Q
    plain = make_actor(AgentConfig(network=MLPNetworkConfig(hidden=(8,))))
    assert not any(isinstance(m, torch.nn.LayerNorm) for m in plain.net)
    obs = torch.from_numpy(_obs(np.random.default_rng(0), 5)) * 30  # large inputs saturate tanh
    assert actor(obs).shape == (5, 2) and bool((actor(obs).abs() <= 1).all())
    assert critic(obs, torch.zeros(5, 2)).shape == (5, 1)
    # inputs scaled inside the network as the paper networks do, or not at all
    raw = make_actor(_mlp(scale_inputs=False))
    assert torch.equal(actor.scale.scale, Actor().scale.scale) and torch.equal(raw.scale.scale, torch.ones(24))


# ------------------------------------------------------------------ the agent's API over MLPs
def test_act_update_and_stats():
    agent = make_agent(_mlp(), 0)
    rng = np.random.default_rng(1)
    a = agent.act(_obs(rng, 5))
    assert a.shape == (5, 2) and a.dtype == np.float32 and np.all(np.abs(a) <= 1)
    assert agent.act(_obs(rng, 1)[0]).shape == (2,)
    batch = random_batch(rng)
    with torch.no_grad():
        q1 = agent.critics[0](torch.from_numpy(batch["obs"]), torch.from_numpy(batch["act"]))
    info = agent.update(batch)
    assert set(info) == {"critic_loss", "actor_loss", "q_mean", "q_max", "target_q_mean", "target_q_max"}
    assert info["actor_loss"] is None and agent.updates == 1  # update 1 of policy_delay 2
    assert info["q_mean"] == pytest.approx(q1.mean().item(), rel=1e-6)
    assert info["q_max"] == pytest.approx(q1.max().item(), rel=1e-6)
    assert agent.update(random_batch(rng))["actor_loss"] is not None


def test_policy_delay_and_polyak_targets():
    agent = make_agent(_mlp(tau=0.25), 0)
    rng = np.random.default_rng(3)
    for k in range(1, 5):
        actor0, t0 = _flat(agent.actor), _flat(agent.critics_target)
        info = agent.update(random_batch(rng))
        on_schedule = k % 2 == 0
        assert (info["actor_loss"] is not None) == on_schedule
        assert (not torch.equal(actor0, _flat(agent.actor))) == on_schedule
        assert (not torch.equal(t0, _flat(agent.critics_target))) == on_schedule
        if on_schedule:  # theta' <- (1 - tau) theta' + tau theta
            assert torch.allclose(_flat(agent.critics_target), 0.75 * t0 + 0.25 * _flat(agent.critics), atol=1e-6)
    ddpg = make_agent(_mlp(algo="ddpg", policy_delay=2), 0)
    assert all(ddpg.update(random_batch(rng))["actor_loss"] is not None for _ in range(2))


def test_targets_smoothing_terminals_and_nstep_horizons():
    cfg = _mlp(policy_noise=5.0, noise_clip=0.1)  # huge noise: the clip decides
    agent = make_agent(cfg, 0)
    batch = random_batch(np.random.default_rng(5))
    batch["done"][:] = 0
    next_obs = torch.from_numpy(batch["next_obs"])
    g = torch.Generator().manual_seed(0)
    g.set_state(agent.noise_rng.get_state())
    with torch.no_grad():
        eps = (torch.randn((B, 2), generator=g) * cfg.policy_noise).clamp(-cfg.noise_clip, cfg.noise_clip)
        a2 = (agent.actor_target(next_obs) + eps).clamp(-1, 1)
        q = torch.min(*(c(next_obs, a2) for c in agent.critics_target))[:, 0]  # clipped double Q
    y = torch.from_numpy(batch["rew"]) + cfg.discount * q
    info = agent.update(batch)
    assert info["target_q_mean"] == pytest.approx(y.mean().item(), rel=1e-5, abs=1e-6)
    # terminal transitions do not bootstrap
    done = dict(batch, done=np.ones(B, np.float32))
    info = make_agent(cfg, 0).update(done)
    assert info["target_q_mean"] == pytest.approx(float(batch["rew"].mean()), abs=1e-6)
    # n-step: gamma^m
    out = {m: make_agent(_mlp(), 0).update({**batch, "horizon": np.full(B, m, np.float32)}) for m in (1, 3)}
    r = float(batch["rew"].astype(np.float64).mean())
    assert out[3]["target_q_mean"] - r == pytest.approx(cfg.discount ** 2 * (out[1]["target_q_mean"] - r), rel=1e-4)


@pytest.mark.parametrize("algo", ["td3", "ddpg"])
def test_learns_one_step_problem(algo):
    # the LayerNorm MLP first follows the still-linear Q to a corner of [-1, 1]^2, as the paper
    # networks do at actor_lr 1e-3 (test_td3), and leaves it after some 300 updates
    agent = make_agent(AgentConfig(algo=algo, critic_lr=3e-3, network=MLPNetworkConfig((64, 64), layer_norm=True)), 0)
    rng = np.random.default_rng(7)
    probe = _obs(np.random.default_rng(8), 64)
    start_err = np.abs(agent.act(probe) - TARGET).mean(axis=0)  # mean over the probe, per action
    for _ in range(600):
        agent.update(bandit_batch(rng))
    err = np.abs(agent.act(probe) - TARGET).mean(axis=0)
    assert start_err.max() > 0.3, start_err
    assert np.all(err < 0.15), err


@pytest.mark.parametrize("algo", ["td3", "ddpg"])
def test_state_dict_round_trip_and_update_many_are_bit_identical(algo):
    cfg = _mlp(algo=algo)
    rng = np.random.default_rng(9)
    batches = [dict(random_batch(rng), horizon=rng.integers(1, 6, B).astype(np.float32)) for _ in range(8)]
    a = make_agent(cfg, 0)
    for bt in batches[:3]:  # an odd count: the resumed agent must keep the delay phase
        a.update(bt)
    state = a.state_dict()
    b = make_agent(cfg, 123)  # other weights until loaded
    b.load_state_dict(copy.deepcopy(state))
    assert b.updates == 3
    infos_a = [a.update(bt) for bt in batches[3:]]
    assert b.update_many(batches[3:]) == infos_a  # includes the smoothing noise stream
    ta, tb = _tensors(a.state_dict()), _tensors(b.state_dict())  # networks, targets, Adam, noise RNG
    assert ta.keys() == tb.keys() and [k for k in ta if not torch.equal(ta[k], tb[k])] == []
    # the snapshot is a copy
    assert not torch.equal(state["actor"]["net.0.weight"], a.actor.state_dict()["net.0.weight"])
    other = "ddpg" if algo == "td3" else "td3"
    with pytest.raises(ValueError, match="checkpoint is for"):
        make_agent(_mlp(algo=other), 0).load_state_dict(state)
    with pytest.raises(ValueError, match="network"):
        make_agent(AgentConfig(algo=algo, network=MLPNetworkConfig(hidden=(64, 48))), 0).load_state_dict(state)


def test_batch_accepts_tensors_and_column_shapes():
    batch = random_batch(np.random.default_rng(10))
    a, b = make_agent(_mlp(), 0), make_agent(_mlp(), 0)
    tb = {k: torch.from_numpy(v) for k, v in batch.items()}
    tb["rew"], tb["done"] = tb["rew"][:, None], tb["done"][:, None]
    assert a.update(batch) == b.update(tb)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_update_act_and_resume():
    agent = make_agent(_mlp(device="cuda"), 0)
    rng = np.random.default_rng(11)
    for _ in range(4):
        info = agent.update(random_batch(rng))
    assert np.isfinite(info["critic_loss"]) and agent.act(_obs(rng, 3)).shape == (3, 2)
    assert next(agent.critics.parameters()).is_cuda
    other = make_agent(_mlp(device="cuda"), 1)
    other.load_state_dict(agent.state_dict())
    batch = random_batch(rng)
    assert agent.update(batch) == other.update(batch)
