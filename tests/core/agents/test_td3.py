"""TD3 / DDPG: learning a one-step problem, the TFC weights training, target smoothing, clipped
double Q, policy delay, and bit-identical resume from ``state_dict``."""

import copy
import dataclasses
import subprocess
import sys

import numpy as np
import pytest
import torch

from expertnav.core.agents import DDPG, TD3, make_agent
from expertnav.core.agents.td3 import FastAdam, flatten_gradients, flatten_parameters
from expertnav.core.agents.threads import cores
from expertnav.core.config import AgentConfig

B = 42
TARGET = np.array([0.4, -0.6], np.float32)  # the best action of the one-step problem


@pytest.fixture(autouse=True)
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _obs(rng, n):
    o = np.empty((n, 24), np.float32)
    o[:, :20] = rng.uniform(0.3, 10, (n, 20))
    o[:, 20] = rng.uniform(0, 10, n)
    o[:, 21] = rng.uniform(-np.pi, np.pi, n)
    o[:, 22:] = rng.uniform(-1, 1, (n, 2))
    return o


def bandit_batch(rng, n=B):
    """One-step problem: r = -|a - TARGET|^2, always terminal."""
    act = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
    return {"obs": _obs(rng, n), "act": act, "rew": -((act - TARGET) ** 2).sum(1),
            "next_obs": _obs(rng, n), "done": np.ones(n, np.float32)}


def random_batch(rng, n=B):
    return {"obs": _obs(rng, n), "act": rng.uniform(-1, 1, (n, 2)).astype(np.float32),
            "rew": rng.normal(size=n).astype(np.float32), "next_obs": _obs(rng, n),
            "done": (rng.random(n) < 0.3).astype(np.float32)}


def _params(module):
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def _changed(before, module):
    return {k for k, v in module.state_dict().items() if not torch.equal(before[k], v)}


def test_make_agent_dispatch_and_config():
    assert isinstance(make_agent(AgentConfig(algo="td3"), 0), TD3)
    ddpg = make_agent(AgentConfig(algo="ddpg"), 0)
    assert isinstance(ddpg, DDPG) and ddpg.critic.n == 1 and ddpg.policy_delay == 1
    with pytest.raises(ValueError):
        make_agent(AgentConfig(algo="sac"), 0)
    # the seed fixes the initial weights
    a, b, c = (make_agent(AgentConfig(), s) for s in (3, 3, 4))
    assert torch.equal(a.actor.decoder[0].weight, b.actor.decoder[0].weight)
    assert not torch.equal(a.actor.decoder[0].weight, c.actor.decoder[0].weight)
    # targets start equal to the online networks
    assert torch.equal(a.critic_target.linear_state.weight, a.critic.linear_state.weight)


def test_act_shapes_and_range():
    agent = make_agent(AgentConfig(), 0)
    rng = np.random.default_rng(0)
    a = agent.act(_obs(rng, 5))
    assert a.shape == (5, 2) and a.dtype == np.float32
    assert np.all(np.abs(a) <= 1)
    one = agent.act(_obs(rng, 1)[0])
    assert one.shape == (2,)
    obs = _obs(rng, 3)
    assert np.array_equal(agent.act(obs), agent.act(obs))  # deterministic


def test_update_stats_and_tfc_weights_train():
    agent = make_agent(AgentConfig(), 0)
    rng = np.random.default_rng(1)
    before = _params(agent.critic)
    info = agent.update(random_batch(rng))
    assert set(info) >= {"critic_loss", "actor_loss", "q_mean", "q_max"}
    assert info["actor_loss"] is None  # update 1 of policy_delay 2
    assert np.isfinite(info["critic_loss"]) and info["q_max"] >= info["q_mean"]
    changed = _changed(before, agent.critic)
    for name in ("linear_state.weight", "linear_action.weight", "linear_action.bias", "fc.weight",
                 "encoder_external_0.weight", "out.weight"):
        assert name in changed, name
    # both members of the twin critic train
    w0 = before["linear_state.weight"]
    w1 = agent.critic.linear_state.weight.detach()
    assert not torch.equal(w0[0], w1[0]) and not torch.equal(w0[1], w1[1])
    info = agent.update(random_batch(rng))
    assert info["actor_loss"] is not None and np.isfinite(info["actor_loss"])


@pytest.mark.parametrize("algo", ["td3", "ddpg"])
def test_state_outliving_an_update_is_normal_tensors(algo):
    """update_many runs in inference_mode; what it leaves behind must work outside of it."""
    agent = make_agent(AgentConfig(algo=algo), 0)
    rng = np.random.default_rng(12)
    agent.update_many([random_batch(rng) for _ in range(3)])
    tensors = [t for m in (agent.actor, agent.critic, agent.actor_target, agent.critic_target)
               for t in m.state_dict().values()]
    tensors += [p.grad for m in (agent.actor, agent.critic) for p in m.parameters()]
    for opt in (agent.actor_opt, agent.critic_opt):
        tensors += [v for st in opt.state.values() for v in st.values()]
    assert tensors and not any(t.is_inference() for t in tensors)
    # autograd through the trained networks, and in-place use of the optimizer state, still work
    obs = torch.from_numpy(_obs(rng, 5))
    agent.actor(obs).sum().backward()
    assert agent.actor.decoder[0].weight.grad.abs().sum() > 0
    agent.load_state_dict(agent.state_dict())
    assert np.isfinite(agent.update(random_batch(rng))["critic_loss"])


def test_q_stats_are_critic_1_on_the_batch():
    agent = make_agent(AgentConfig(), 0)
    batch = random_batch(np.random.default_rng(2))
    with torch.no_grad():
        q1 = agent.critic.q1(torch.from_numpy(batch["obs"]), torch.from_numpy(batch["act"]))
    info = agent.update(batch)
    assert info["q_mean"] == pytest.approx(q1.mean().item(), rel=1e-5, abs=1e-6)
    assert info["q_max"] == pytest.approx(q1.max().item(), rel=1e-5, abs=1e-6)


def test_policy_delay_actor_and_targets_update_every_second_step():
    agent = make_agent(AgentConfig(policy_delay=2), 0)
    rng = np.random.default_rng(3)
    for k in range(1, 7):
        actor0, at0, ct0 = _params(agent.actor), _params(agent.actor_target), _params(agent.critic_target)
        info = agent.update(random_batch(rng))
        on_schedule = k % 2 == 0
        assert (info["actor_loss"] is not None) == on_schedule
        assert bool(_changed(actor0, agent.actor)) == on_schedule
        assert bool(_changed(at0, agent.actor_target)) == on_schedule
        assert bool(_changed(ct0, agent.critic_target)) == on_schedule
    assert agent.updates == 6
    ddpg = make_agent(AgentConfig(algo="ddpg", policy_delay=2), 0)
    for _ in range(2):
        a0 = _params(ddpg.actor)
        assert ddpg.update(random_batch(rng))["actor_loss"] is not None
        assert _changed(a0, ddpg.actor)


def test_soft_update_is_polyak_with_tau():
    agent = make_agent(AgentConfig(tau=0.25), 0)
    rng = np.random.default_rng(4)
    t0 = agent.critic_target.fc.weight.detach().clone()
    agent.update(random_batch(rng))
    agent.update(random_batch(rng))  # actor + soft update
    w = agent.critic.fc.weight.detach()
    assert torch.allclose(agent.critic_target.fc.weight, 0.75 * t0 + 0.25 * w, atol=1e-6)


def _expected_target_mean(agent, batch, cfg, smoothing):
    """r + gamma min_k C'_k(s', a') recomputed from the public target networks, with the
    smoothing noise drawn from a copy of the agent's noise generator; also returns a' and A'(s')."""
    next_obs = torch.from_numpy(batch["next_obs"])
    g = torch.Generator().manual_seed(0)
    g.set_state(agent.noise_rng.get_state())
    with torch.no_grad():
        a_det = agent.actor_target(next_obs)
        eps = torch.randn(a_det.shape, generator=g) * cfg.policy_noise
        a_used = (a_det + (eps.clamp(-cfg.noise_clip, cfg.noise_clip) if smoothing else 0)).clamp(-1, 1)
        a_unclipped = (a_det + eps).clamp(-1, 1)
        q = agent.critic_target(next_obs, a_used)
        q_unclipped = agent.critic_target(next_obs, a_unclipped)
    r = torch.from_numpy(batch["rew"])
    y = r + cfg.discount * q.min(0).values  # clipped double Q
    y_unclipped = r + cfg.discount * q_unclipped.min(0).values
    return y.mean().item(), y_unclipped.mean().item(), a_used, a_det


def test_target_smoothing_clipped_noise_and_min_of_twins():
    cfg = AgentConfig(policy_noise=5.0, noise_clip=0.1)  # huge noise: the clip decides
    agent = make_agent(cfg, 0)
    batch = random_batch(np.random.default_rng(5))
    batch["done"][:] = 0
    y, y_unclipped, a_used, a_det = _expected_target_mean(agent, batch, cfg, smoothing=True)
    diff = (a_used - a_det).abs()
    assert diff.max() <= 0.1 + 1e-6 and (diff > 0.09).float().mean() > 0.5  # mostly at the clip
    info = agent.update(batch)
    assert info["target_q_mean"] == pytest.approx(y, rel=1e-5, abs=1e-5)
    assert abs(info["target_q_mean"] - y_unclipped) > 1e-4  # the noise clip matters here

    ddpg_cfg = AgentConfig(algo="ddpg", policy_noise=5.0)
    ddpg = make_agent(ddpg_cfg, 0)
    y, y_noisy, a_used, a_det = _expected_target_mean(ddpg, batch, ddpg_cfg, smoothing=False)
    assert torch.equal(a_used, a_det)
    info = ddpg.update(batch)
    assert info["target_q_mean"] == pytest.approx(y, rel=1e-5, abs=1e-5)  # DDPG: no smoothing
    assert abs(info["target_q_mean"] - y_noisy) > 1e-4


def test_terminal_transitions_do_not_bootstrap():
    agent = make_agent(AgentConfig(), 0)
    batch = random_batch(np.random.default_rng(6))
    batch["done"][:] = 1
    info = agent.update(batch)
    assert info["target_q_mean"] == pytest.approx(float(batch["rew"].mean()), abs=1e-6)
    assert info["target_q_max"] == pytest.approx(float(batch["rew"].max()), abs=1e-6)


def test_nstep_target_bootstraps_with_gamma_to_the_horizon():
    batch = random_batch(np.random.default_rng(9))
    batch["done"][:] = 0
    info = {}
    for m in (1, 3):
        agent = make_agent(AgentConfig(), 0)  # same weights and smoothing noise for both
        info[m] = agent.update({**batch, "horizon": np.full(B, m, np.float32)})
    r = float(batch["rew"].astype(np.float64).mean())
    gamma = AgentConfig().discount
    assert info[3]["target_q_mean"] - r == pytest.approx(gamma ** 2 * (info[1]["target_q_mean"] - r), rel=1e-4)
    assert abs(info[1]["target_q_mean"] - r) > 1e-3  # the bootstrap term is not zero


@pytest.mark.parametrize("algo", ["td3", "ddpg"])
def test_learns_one_step_problem(algo):
    # actor_lr 1e-4: at 1e-3 the actor first follows the still-linear Q to a corner of [-1, 1]^2
    # and sits in tanh saturation for a few hundred updates (TD3 gets out, DDPG slower)
    agent = make_agent(AgentConfig(algo=algo, actor_lr=1e-4), 0)
    rng = np.random.default_rng(7)
    probe = _obs(np.random.default_rng(8), 64)
    start_err = np.abs(agent.act(probe) - TARGET).max(axis=0)
    for _ in range(300):
        agent.update(bandit_batch(rng))
    err = np.abs(agent.act(probe) - TARGET).max(axis=0)
    assert np.all(start_err > 0.3), start_err
    assert np.all(err < 0.12), err


def _tensors(d, prefix=""):
    """Every tensor of a nested state dict, by dotted key."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_tensors(v, f"{prefix}{k}."))
        elif torch.is_tensor(v):
            out[prefix + str(k)] = v
    return out


def test_state_dict_round_trip_is_bit_identical():
    cfg = AgentConfig()
    rng = np.random.default_rng(9)
    batches = [random_batch(rng) for _ in range(8)]
    a = make_agent(cfg, 0)
    for bt in batches[:3]:  # an odd count: the resumed agent must keep the delay phase
        a.update(bt)
    state = a.state_dict()
    b = make_agent(cfg, 123)  # different weights until loaded
    b.load_state_dict(copy.deepcopy(state))
    assert b.updates == 3
    infos_a = [a.update(bt) for bt in batches[3:]]
    infos_b = [b.update(bt) for bt in batches[3:]]
    assert infos_a == infos_b  # includes the smoothing noise stream
    ta, tb = _tensors(a.state_dict()), _tensors(b.state_dict())  # networks, targets, Adam, noise RNG
    assert ta.keys() == tb.keys()
    assert [k for k in ta if not torch.equal(ta[k], tb[k])] == []
    # the snapshot is a copy: training after state_dict() does not change it
    assert not torch.equal(state["actor"]["decoder.0.weight"], a.actor.state_dict()["decoder.0.weight"])
    for opt in ("actor_opt", "critic_opt"):  # nor the optimizer state it holds
        live = getattr(a, opt).state_dict()["state"][0]["exp_avg"]
        assert not torch.equal(state[opt]["state"][0]["exp_avg"], live), opt
    assert not torch.equal(state["noise_rng"], a.noise_rng.get_state())
    with pytest.raises(ValueError):
        make_agent(dataclasses.replace(cfg, algo="ddpg"), 0).load_state_dict(state)


def test_batch_accepts_tensors_and_column_shapes():
    rng = np.random.default_rng(10)
    batch = random_batch(rng)
    a, b = make_agent(AgentConfig(), 0), make_agent(AgentConfig(), 0)
    tb = {k: torch.from_numpy(v) for k, v in batch.items()}
    tb["rew"], tb["done"] = tb["rew"][:, None], tb["done"][:, None]
    assert a.update(batch) == b.update(tb)


@pytest.mark.skipif(cores() < 2, reason="one core")
@pytest.mark.parametrize("algo", ["td3", "ddpg"])
def test_parallel_threads_give_the_one_thread_updates_bit_for_bit(algo):
    one, two = (make_agent(AgentConfig(algo=algo, parallel_threads=k), 0) for k in (1, 2))
    assert (one.threads, two.threads) == (1, 2)
    rng = np.random.default_rng(12)
    for g in (1, 4, 3, 1, 2, 1):  # the joint pass (g = 1) and the shared target pass, across delays
        batches = [random_batch(rng) for _ in range(g)]
        assert one.update_many(batches) == two.update_many(batches)
        assert torch.get_num_threads() == 1  # the learner's own count, restored
    a, b = _tensors(one.state_dict()), _tensors(two.state_dict())
    assert a.keys() == b.keys()
    assert [k for k in a if not torch.equal(a[k], b[k])] == []


_POOL_SCRIPT = """
import sys, warnings, torch
torch.set_num_threads(2)
if sys.argv[1] == "pool_first":
    torch.ones(1 << 20).mul_(2.0)  # starts torch's thread pool before the flush-denormal flag
from expertnav.core.agents import make_agent
from expertnav.core.config import AgentConfig
with warnings.catch_warnings(record=True) as w:
    warnings.simplefilter("always")
    agent = make_agent(AgentConfig(), 0)
print(agent.threads, sum(issubclass(x.category, RuntimeWarning) for x in w))
"""


@pytest.mark.skipif(cores() < 2, reason="one core")
@pytest.mark.parametrize("order, expected", [("agent_first", "2 0"), ("pool_first", "1 1")])
def test_pool_threads_that_keep_denormals_fall_back_to_one_thread(order, expected):
    out = subprocess.run([sys.executable, "-c", _POOL_SCRIPT, order], capture_output=True, text=True,
                         check=True).stdout
    assert out.split("\n")[-2] == expected


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_update_and_act():
    agent = make_agent(AgentConfig(device="cuda"), 0)
    rng = np.random.default_rng(11)
    for _ in range(4):
        info = agent.update(random_batch(rng))
    assert np.isfinite(info["critic_loss"])
    assert agent.act(_obs(rng, 3)).shape == (3, 2)
    assert agent.critic.linear_state.weight.is_cuda
    # a CUDA checkpoint resumes bit-identically on CUDA too
    other = make_agent(AgentConfig(device="cuda"), 1)
    other.load_state_dict(agent.state_dict())
    batch = random_batch(rng)
    assert agent.update(batch) == other.update(batch)


def test_fast_adam_matches_torch_fused_adam_bit_for_bit():
    torch.manual_seed(0)
    ref_p = [torch.nn.Parameter(torch.randn(30, 20)), torch.nn.Parameter(torch.randn(20))]
    our_p = [torch.nn.Parameter(p.detach().clone()) for p in ref_p]
    ref = torch.optim.Adam(ref_p, lr=1e-2, fused=True)
    ours = FastAdam(our_p, lr=1e-2)
    for step in range(6):
        grads = [torch.randn_like(p) for p in ref_p]
        ref.zero_grad()
        ours.zero_grad()
        for p, q, g in zip(ref_p, our_p, grads):
            p.grad, q.grad = g.clone(), g.clone()
        ref.step()
        ours.step()
        if step == 2:  # reload mid-way: the cached state must follow
            ours.load_state_dict(ours.state_dict())
        for p, q in zip(ref_p, our_p):
            assert torch.equal(p, q), step
    # one private step counter; every parameter's saved step follows it
    assert [ours.state[p]["step"].item() for p in our_p] == [6, 6]
    assert [s["step"].item() for s in ours.state_dict()["state"].values()] == [6, 6]


def test_per_parameter_optimizer_state_of_older_checkpoints_loads():
    """Checkpoints written before the actor's flat optimizer hold one Adam entry per parameter."""
    from expertnav.core.agents.td3 import flat_adam_state

    rng = np.random.default_rng(13)
    batches = [random_batch(rng) for _ in range(6)]
    a = make_agent(AgentConfig(), 0)
    for bt in batches[:4]:
        a.update(bt)
    state = a.state_dict()
    flat = state["actor_opt"]["state"][0]
    sizes = [p.numel() for p in a.actor.parameters()]
    old = {"param_groups": [{**state["actor_opt"]["param_groups"][0], "params": list(range(len(sizes)))}],
           "state": {i: {"step": flat["step"].clone(), "exp_avg": m, "exp_avg_sq": v} for i, (m, v) in
                     enumerate(zip(flat["exp_avg"].split(sizes), flat["exp_avg_sq"].split(sizes)))}}
    converted = flat_adam_state(old)
    assert torch.equal(converted["state"][0]["exp_avg_sq"], flat["exp_avg_sq"])
    b = make_agent(AgentConfig(), 1)
    b.load_state_dict({**state, "actor_opt": old})
    assert [a.update(bt) for bt in batches[4:]] == [b.update(bt) for bt in batches[4:]]
    for (n, p), (_, q) in zip(a.actor.named_parameters(), b.actor.named_parameters()):
        assert torch.equal(p, q), n


@pytest.mark.parametrize("algo", ["td3", "ddpg"])
@pytest.mark.parametrize("first, sizes", [(0, [4, 4]), (1, [3, 1, 5]), (2, [2])])
def test_update_many_equals_single_updates_bit_for_bit(algo, first, sizes):
    """update_many shares the target pass of the updates up to each actor step; the result must
    be exactly that of update() one batch at a time, from any phase of the policy delay, with
    n-step horizons in the batches."""
    rng = np.random.default_rng(14)
    batches = [dict(random_batch(rng), horizon=rng.integers(1, 6, B).astype(np.float32))
               for _ in range(first + sum(sizes))]
    a, b = make_agent(AgentConfig(algo=algo), 0), make_agent(AgentConfig(algo=algo), 0)
    for bt in batches[:first]:  # the same starting phase for both
        a.update(bt)
        b.update(bt)
    infos_a, infos_b, i = [], [], first
    for g in sizes:
        infos_a += [a.update(bt) for bt in batches[i:i + g]]
        infos_b += b.update_many(batches[i:i + g])
        i += g
    assert infos_a == infos_b
    assert a.updates == b.updates == len(batches)
    for name in ("actor", "critic", "actor_target", "critic_target"):
        sa, sb = getattr(a, name).state_dict(), getattr(b, name).state_dict()
        for k in sa:
            assert torch.equal(sa[k], sb[k]), (name, k)
    assert torch.equal(a.noise_rng.get_state(), b.noise_rng.get_state())


@pytest.mark.parametrize("widths", [(3, 5, 7), (24, 801, 36), (3, 601, 800, 2)])
def test_flat_parameters_keep_values_and_order_with_the_largest_on_a_cache_line(widths):
    torch.manual_seed(0)
    net = torch.nn.Sequential(*[torch.nn.Linear(a, b) for a, b in zip(widths, widths[1:])])
    before = [p.detach().clone() for p in net.parameters()]
    flat = flatten_parameters(net)
    grad = flatten_gradients(net, flat)
    params = list(net.parameters())
    largest = max(range(len(params)), key=lambda i: params[i].numel())
    assert params[largest].data_ptr() % 64 == 0 and params[largest].grad.data_ptr() % 64 == 0
    offset = 0  # each parameter (and gradient) is the next piece of the flat vector, values kept
    for p, b in zip(params, before):
        assert p.data_ptr() == flat.data_ptr() + 4 * offset and p.grad.data_ptr() == grad.data_ptr() + 4 * offset
        assert torch.equal(p, b)
        offset += p.numel()
    assert offset == flat.numel() == grad.numel() and flat.grad is grad and not grad.any()
    flat.data.mul_(2.0)  # the views follow the flat vector
    assert torch.equal(params[largest], 2 * before[largest])


def test_the_actors_big_weight_and_its_gradient_start_on_a_cache_line():
    agent = make_agent(AgentConfig(), 0)
    for actor in (agent.actor, agent.actor_target):
        assert actor.decoder[2].weight.data_ptr() % 64 == 0
    assert agent.actor.decoder[2].weight.grad.data_ptr() % 64 == 0
