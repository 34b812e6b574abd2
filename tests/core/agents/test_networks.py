"""Networks of Tables 1-2: layer shapes, input scaling, the TFC layer and the stacked twin critic."""

import math

import pytest
import torch
from torch import nn

from expertnav.core.agents import networks
from expertnav.core.agents.networks import Actor, Critic, CriticEnsemble, StackedLinear, TwinCritic

# (in, out) of every Linear, in order, as Tables 1 and 2 list them.
ENCODERS = [(20, 20), (20, 10), (4, 4), (4, 8), (18, 18), (18, 36)]
ACTOR_TABLE = ENCODERS + [(36, 800), (800, 600), (600, 2)]
CRITIC_TABLE = ENCODERS + [(36, 800), (800, 600), (2, 600), (600, 1)]


def _linears(module: nn.Module, kind=nn.Linear):
    return [(name, m) for name, m in module.named_modules() if isinstance(m, kind)]


def _obs(b=8, seed=0):
    g = torch.Generator().manual_seed(seed)
    o = torch.rand(b, 24, generator=g)
    o[:, :20] *= 10.0
    o[:, 20] *= 10.0
    o[:, 21] = (o[:, 21] * 2 - 1) * math.pi
    o[:, 22:] = o[:, 22:] * 2 - 1
    return o


def test_actor_layers_match_table_1():
    actor = Actor()
    shapes = [(m.in_features, m.out_features) for _, m in _linears(actor)]
    assert shapes == ACTOR_TABLE
    names = [n for n, _ in _linears(actor)]
    assert names[:2] == ["encoder.external.0", "encoder.external.2"]
    assert names[2:4] == ["encoder.internal.0", "encoder.internal.2"]
    assert all(m.bias is not None for _, m in _linears(actor))
    # ReLU between the layers and Tanh at the end (Table 1)
    assert isinstance(actor.decoder[-1], nn.Tanh)
    assert [type(m) for m in actor.decoder] == [nn.Linear, nn.ReLU, nn.Linear, nn.ReLU, nn.Linear, nn.Tanh]


def test_critic_layers_match_table_2():
    critic = Critic()
    shapes = [(m.in_features, m.out_features) for _, m in _linears(critic)]
    assert shapes == CRITIC_TABLE
    assert critic.linear_state.bias is None  # W_s has no bias
    assert critic.linear_action.bias is not None  # b_a


def test_twin_critic_layers_match_table_2_per_member():
    twin = TwinCritic()
    layers = _linears(twin, StackedLinear)
    assert [(m.in_features, m.out_features) for _, m in layers] == CRITIC_TABLE
    for _, m in layers:
        assert m.n == 2 and m.weight.shape == (2, m.in_features, m.out_features)
    assert twin.linear_state.bias is None


def test_actor_output_range_and_shape():
    a = Actor()(_obs(16) * 50)  # large inputs saturate tanh but stay within [-1, 1]
    assert a.shape == (16, 2)
    assert torch.all(a.abs() <= 1.0)


def test_input_scaling_is_a_buffer_inside_the_network():
    actor = Actor(scale_inputs=True)
    s = actor.scale.scale
    assert "scale.scale" in actor.state_dict()
    assert torch.allclose(s[:21], torch.full((21,), 0.1))
    assert s[21].item() == pytest.approx(1 / math.pi)
    assert torch.equal(s[22:], torch.ones(2))
    assert not any(p is s for p in actor.parameters())
    raw = Actor(scale_inputs=False)
    raw.load_state_dict({k: v for k, v in actor.state_dict().items() if k != "scale.scale"}, strict=False)
    obs = _obs()
    assert torch.allclose(actor(obs), raw(obs * s), atol=1e-6)
    assert not torch.allclose(actor(obs), raw(obs), atol=1e-3)


def test_critic_tfc_formula():
    torch.manual_seed(1)
    c = Critic()
    obs, act = _obs(), torch.rand(8, 2) * 2 - 1
    s = c.encoder(c.scale(obs))
    h = torch.relu(c.fc(s))
    tfc = torch.relu(h @ c.linear_state.weight.T + act @ c.linear_action.weight.T + c.linear_action.bias)
    assert torch.allclose(c(obs, act), c.out(tfc), atol=1e-5)


def test_twin_critic_equals_two_independent_critics():
    torch.manual_seed(2)
    c1, c2 = Critic(), Critic()
    twin = TwinCritic.from_critics([c1, c2])
    obs, act = _obs(12), torch.rand(12, 2) * 2 - 1
    q = twin(obs, act)
    assert q.shape == (2, 12)
    assert torch.allclose(q[0], c1(obs, act)[:, 0], atol=1e-5)
    assert torch.allclose(q[1], c2(obs, act)[:, 0], atol=1e-5)
    assert torch.allclose(twin.q1(obs, act), q[0], atol=1e-6)
    assert torch.allclose(twin.q2(obs, act), q[1], atol=1e-6)
    assert not torch.allclose(q[0], q[1])  # different weights
    # and back to plain critics
    m1 = twin.member(1)
    assert isinstance(m1, Critic)
    for (n, p), (_, r) in zip(m1.named_parameters(), c2.named_parameters()):
        assert torch.equal(p, r), n


def test_twin_members_are_independent_under_gradients():
    twin = TwinCritic()
    obs, act = _obs(), torch.rand(8, 2) * 2 - 1
    twin.q1(obs, act).sum().backward()
    for name, p in twin.named_parameters():
        assert p.grad is not None, name
        assert torch.count_nonzero(p.grad[1]) == 0, name  # critic 2 untouched by critic 1's Q
        assert torch.count_nonzero(p.grad[0]) > 0, name


def test_default_init_like_nn_linear():
    twin = TwinCritic()
    w = twin.linear_state.weight  # (2, 800, 600): U(-1/sqrt(800), 1/sqrt(800))
    bound = 1 / math.sqrt(800)
    assert w.abs().max() <= bound + 1e-7
    assert w.std().item() == pytest.approx(bound / math.sqrt(3), rel=0.05)
    assert not torch.equal(w[0], w[1])


def test_ensemble_of_one():
    ens = CriticEnsemble(1)
    c = ens.member(0)
    obs, act = _obs(), torch.rand(8, 2) * 2 - 1
    assert ens(obs, act).shape == (1, 8)
    assert torch.allclose(ens(obs, act)[0], c(obs, act)[:, 0], atol=1e-5)


def _twin_and_critics(seed=3):
    torch.manual_seed(seed)
    c1, c2 = Critic(), Critic()
    return TwinCritic.from_critics([c1, c2]), (c1, c2)


def test_manual_td_gradients_equal_autograd_of_the_paper_critics():
    twin, critics = _twin_and_critics()
    obs, act, y = _obs(42), torch.rand(42, 2) * 2 - 1, torch.randn(42)
    loss, q = twin.td_backward(obs, act, y)
    ref_loss = sum(((c(obs, act)[:, 0] - y) ** 2).mean() for c in critics)
    ref_loss.backward()
    assert loss.item() == pytest.approx(ref_loss.item(), rel=1e-5)
    assert torch.allclose(q, torch.stack([c(obs, act)[:, 0] for c in critics]), atol=1e-5)
    # every stacked gradient equals the plain critic's autograd gradient, member by member
    grads = {}
    for k, c in enumerate(critics):
        for name, p in c.named_parameters():
            grads.setdefault(name, []).append(p.grad)
    for name, layer in _linears(twin, StackedLinear):
        ref = name.replace("_", ".", 2) if name.startswith("encoder") else name
        for k in range(2):
            assert torch.allclose(layer.weight.grad[k], grads[ref + ".weight"][k].T, rtol=1e-4, atol=1e-6), name
            if layer.bias is not None:
                assert torch.allclose(layer.bias.grad[k, 0], grads[ref + ".bias"][k], rtol=1e-4, atol=1e-6), name
    # the TFC weights W_s, W_a, b_a get non-zero gradients
    for layer in (twin.linear_state, twin.linear_action):
        assert torch.count_nonzero(layer.weight.grad) > 0
    assert torch.count_nonzero(twin.linear_action.bias.grad) > 0


def test_manual_td_gradients_equal_autograd_of_the_ensemble():
    twin, _ = _twin_and_critics(4)
    obs, act, y = _obs(42), torch.rand(42, 2) * 2 - 1, torch.randn(42)
    (twin(obs, act) - y).square().mean(1).sum().backward()
    auto = {n: p.grad.clone() for n, p in twin.named_parameters()}
    twin.td_backward(obs, act, y)
    for n, p in twin.named_parameters():
        assert torch.allclose(p.grad, auto[n], rtol=1e-5, atol=1e-7), n


def test_action_gradient_equals_autograd():
    twin, (c1, c2) = _twin_and_critics(5)
    obs = _obs(16)
    act = (torch.rand(16, 2) * 2 - 1).requires_grad_(True)
    for k, c in enumerate((c1, c2)):
        q, da = twin.action_gradient(obs, act.detach(), member=k)
        ref = c(obs, act)[:, 0]
        (g,) = torch.autograd.grad(ref.sum(), act)
        assert torch.allclose(q, ref, atol=1e-5)
        assert torch.allclose(da, g, rtol=1e-4, atol=1e-6)
    assert all(p.grad is None for p in twin.parameters())  # the critic itself gets no gradient


def test_manual_actor_gradients_equal_autograd_and_write_in_place():
    torch.manual_seed(6)
    actor = Actor()
    obs = _obs(42, seed=1)
    g = torch.randn(42, 2)
    (actor(obs) * g).sum().backward()
    auto = {n: p.grad.clone() for n, p in actor.named_parameters()}
    views = {n: torch.full_like(p, 7.0) for n, p in actor.named_parameters()}
    for n, p in actor.named_parameters():
        p.grad = views[n]  # stale values, to be overwritten in place
    acts = actor.activations(obs)
    assert torch.equal(acts.a, actor(obs).detach())
    actor.backward_(acts, g)
    for n, p in actor.named_parameters():
        assert p.grad is views[n], n  # written into the existing tensor
        assert torch.allclose(p.grad, auto[n], rtol=1e-4, atol=1e-6), n
        assert torch.count_nonzero(p.grad) > 0, n


@pytest.mark.parametrize("rows", [16, 42, 84])  # acting, one batch, the target pass of two batches
def test_blocked_actor_passes_equal_the_plain_ones_bit_for_bit(rows):
    """Actor.activations / backward_ with blocks=2 (the two big layers as products batched over
    two blocks of output features, each run on two threads) give the plain one-thread values
    exactly; the agent relies on it to use a second core without changing any result."""
    torch.manual_seed(8)
    actor, obs, g = Actor(), _obs(rows, seed=2), torch.randn(rows, 2)
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        plain = actor.activations(obs)
        actor.backward_(plain, g)
        grads = {k: p.grad.clone() for k, p in actor.named_parameters()}
        blocked = actor.activations(obs, blocks=2)
        actor.backward_(blocked, g, blocks=2)
        assert torch.get_num_threads() == 1  # restored after each blocked product
    finally:
        torch.set_num_threads(n)
    for name, a, b in zip(plain._fields, plain, blocked):
        assert torch.equal(a, b), name
    for k, p in actor.named_parameters():
        assert torch.equal(p.grad, grads[k]), k


def test_joined_ensembles_share_weights_and_run_members_on_their_own_inputs():
    twin_a, (c1, c2) = _twin_and_critics(7)
    twin_b, (c3, c4) = _twin_and_critics(8)
    rng_state = torch.get_rng_state()
    joint = CriticEnsemble.join(twin_a, twin_b)
    assert torch.equal(torch.get_rng_state(), rng_state)  # no initialisation draws
    assert joint.n == 4
    for name, layer in _linears(joint, StackedLinear):
        a, b = getattr(twin_a, name).weight, getattr(twin_b, name).weight
        assert a.data_ptr() == layer.weight.data_ptr()  # views, no copies
        assert b.data_ptr() == layer.weight[2:].data_ptr()
    obs, obs2 = _obs(10, seed=2), _obs(10, seed=3)
    act, act2 = torch.rand(10, 2) * 2 - 1, torch.rand(10, 2) * 2 - 1
    with torch.no_grad():
        acts = joint.activations(torch.stack([obs, obs, obs2, obs2]), torch.stack([act, act, act2, act2]))
        q = acts.q[..., 0]
        for k, (c, o, a) in enumerate(((c1, obs, act), (c2, obs, act), (c3, obs2, act2), (c4, obs2, act2))):
            assert torch.allclose(q[k], c(o, a)[:, 0], atol=1e-5), k
        # an update of a member is an update of the joint weights
        twin_b.fc.weight.add_(1.0)
        assert torch.equal(joint.fc.weight[2:], twin_b.fc.weight)
    # the TD backward from the joint pass equals the twin's own
    y = torch.randn(10)
    loss_joint, q_joint = twin_a.td_backward_from(acts, y)
    grads = {n: p.grad.clone() for n, p in twin_a.named_parameters()}
    loss, q_own = twin_a.td_backward(obs, act, y)
    assert torch.equal(loss_joint, loss) and torch.equal(q_joint, q_own)
    for n, p in twin_a.named_parameters():
        assert torch.equal(p.grad, grads[n]), n


@pytest.mark.parametrize("transposed_from", [20_000, math.inf])
@pytest.mark.parametrize("n, inn, out", [(1, 600, 1), (2, 600, 1), (4, 600, 1), (2, 36, 800), (1, 800, 600),
                                         (2, 800, 600), (2, 20, 20)])
def test_stacked_input_gradient_is_the_plain_product_bit_for_bit(n, inn, out, transposed_from, monkeypatch):
    # backward_ takes other routes to g W^T (one multiply for a single output, (W g^T)^T for the
    # big layers where the CPU has AVX-512) and to x^T g ((g^T x)^T for a single output over two or
    # more members, once the gradient exists); each must give the plain batched product's values exactly
    monkeypatch.setattr(networks, "_TRANSPOSED_INPUT_GRAD", transposed_from)
    torch.manual_seed(n * inn + out)
    layer = StackedLinear(n, inn, out)
    for rows in (42, 84, 5):  # the first call creates the gradient, the others write into it
        x, g = torch.relu(torch.randn(n, rows, inn)), torch.randn(n, rows, out)
        got = layer.backward_(x, g)
        assert got.shape == (n, rows, inn) and got.is_contiguous()
        if rows == 42:  # the batch the (W g^T)^T route was measured at (at 1-5 rows AVX2 MKL rounds it otherwise)
            assert torch.equal(got, torch.bmm(g, layer.weight.detach().transpose(1, 2)))
        assert layer.weight.grad.shape == (n, inn, out)
        assert torch.equal(layer.weight.grad, torch.bmm(x.transpose(1, 2), g))


def test_transposed_input_gradient_only_on_the_cpu(monkeypatch):
    # the route was measured on CPUs: on any other device the input gradient is the plain product
    # g W^T (one batched product), whatever the threshold; the meta device stands in for a GPU
    from torch.utils._python_dispatch import TorchDispatchMode

    class Ops(TorchDispatchMode):
        def __init__(self):
            super().__init__()
            self.calls = []

        def __torch_dispatch__(self, func, types, args=(), kwargs=None):
            self.calls.append((func, [tuple(a.shape) for a in args if isinstance(a, torch.Tensor)]))
            return func(*args, **(kwargs or {}))

    monkeypatch.setattr(networks, "_TRANSPOSED_INPUT_GRAD", 0)
    for device, input_grad_operands in (("cpu", [(2, 80, 60), (2, 60, 42)]),  # W, g^T
                                        ("meta", [(2, 42, 60), (2, 60, 80)])):  # g, W^T
        with torch.device(device):
            layer = StackedLinear(2, 80, 60)
            x, g = torch.randn(2, 42, 80), torch.randn(2, 42, 60)
        with Ops() as ops:
            got = layer.backward_(x, g)
        bmms = [shapes for func, shapes in ops.calls if func is torch.ops.aten.bmm.default]  # weight grad, input grad
        assert bmms[-1] == input_grad_operands and got.shape == (2, 42, 80)


@pytest.mark.parametrize("capability, expected", [("AVX512", 20_000), ("AVX2", math.inf), ("DEFAULT", math.inf)])
def test_transposed_input_gradient_only_with_avx512(capability, expected, monkeypatch):
    monkeypatch.setattr(torch.backends.cpu, "get_cpu_capability", lambda: capability)
    assert networks._transposed_input_grad_from() == expected
