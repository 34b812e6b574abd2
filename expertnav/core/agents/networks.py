"""Actor and critic networks of Tables 1-2 / Figure 2, and a twin critic evaluated in one pass.

Input of every network: the observation of eq 15, a float32 tensor ``(B, 24)``:
``obs[:, :20]`` lidar bags (m, in ``[0, 10]``), ``obs[:, 20]`` delta (m), ``obs[:, 21]`` theta (rad),
``obs[:, 22]`` v_{t-1} (m/s), ``obs[:, 23]`` w_{t-1} (rad/s). The critics also take the action
``a`` ``(B, 2)`` in actor space ``[-1, 1]^2`` (eq 16).

With ``scale_inputs=True`` the observation is scaled inside the network by a fixed buffer
(lidar / 10, delta / 10, theta / pi, v and w unchanged), so exporting a network exports its scaling;
stored data is never scaled.

:class:`Critic` is one paper critic. :class:`CriticEnsemble` (and :class:`TwinCritic`, n = 2) holds
``n`` such critics with their weights stacked along a leading axis, so that all of them run as one
batched matmul per layer (``torch.baddbmm``); mathematically they are ``n`` independent critics
(no shared weights), and :meth:`CriticEnsemble.member` gives each back as a plain :class:`Critic`.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Optional, Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from expertnav.core.agents.threads import ThreadCount
from expertnav.core.constants import ACT_DIM, MAX_RANGE, N_BAGS, OBS_DIM

N_INTERNAL = OBS_DIM - N_BAGS  #: (delta, theta, v_{t-1}, w_{t-1})

# Layer widths of Tables 1-2.
EXT_HIDDEN, EXT_OUT = 20, 10  #: external (lidar) state encoder
INT_HIDDEN, INT_OUT = 4, 8  #: internal state encoder
STATE_HIDDEN, STATE_OUT = 18, 36  #: state encoder after the concatenation 10 + 8
DEC_1, DEC_2 = 800, 600  #: action decoder / Q-value decoder widths


def observation_scale() -> Tensor:
    """The fixed per-feature input scale ``(24,)``: lidar / 10, delta / 10, theta / pi, v, w as is."""
    s = torch.ones(OBS_DIM)
    s[:N_BAGS] = 1.0 / MAX_RANGE
    s[N_BAGS] = 1.0 / MAX_RANGE
    s[N_BAGS + 1] = 1.0 / math.pi
    return s


class ObservationScale(nn.Module):
    """Multiplies ``(B, 24)`` observations by the fixed buffer ``scale`` (24,).

    ``scale`` is :func:`observation_scale` when ``enabled``, else ones. It is saved in the
    ``state_dict``, so loaded weights bring the scaling they were trained with.
    """

    def __init__(self, enabled: bool = True) -> None:
        super().__init__()
        self.enabled = enabled
        self.register_buffer("scale", observation_scale() if enabled else torch.ones(OBS_DIM))

    def forward(self, obs: Tensor) -> Tensor:
        return obs * self.scale


class StateEncoder(nn.Module):
    """External (lidar), internal and state encoders of Tables 1-2: ``(B, 24) -> (B, 36)``."""

    def __init__(self) -> None:
        super().__init__()
        self.external = nn.Sequential(
            nn.Linear(N_BAGS, EXT_HIDDEN), nn.ReLU(), nn.Linear(EXT_HIDDEN, EXT_OUT)
        )
        self.internal = nn.Sequential(
            nn.Linear(N_INTERNAL, INT_HIDDEN), nn.ReLU(), nn.Linear(INT_HIDDEN, INT_OUT)
        )
        self.state = nn.Sequential(
            nn.Linear(EXT_OUT + INT_OUT, STATE_HIDDEN), nn.ReLU(), nn.Linear(STATE_HIDDEN, STATE_OUT)
        )

    def forward(self, x: Tensor) -> Tensor:
        """``x`` (B, 24) already scaled -> state encoding (B, 36)."""
        ext = self.external(x[..., :N_BAGS])
        internal = self.internal(x[..., N_BAGS:])
        return self.state(torch.cat([ext, internal], dim=-1))


class Actor(nn.Module):
    """Actor A of Table 1: observation ``(B, 24)`` -> action ``(B, 2)`` in ``(-1, 1)`` (tanh)."""

    def __init__(self, scale_inputs: bool = True) -> None:
        super().__init__()
        self.scale = ObservationScale(scale_inputs)
        self.encoder = StateEncoder()
        self.decoder = nn.Sequential(  # "Action Decoder"
            nn.Linear(STATE_OUT, DEC_1), nn.ReLU(),
            nn.Linear(DEC_1, DEC_2), nn.ReLU(),
            nn.Linear(DEC_2, ACT_DIM), nn.Tanh(),
        )

    def forward(self, obs: Tensor) -> Tensor:
        return self.decoder(self.encoder(self.scale(obs)))

    # -- manual gradients (no autograd graph: the TD3 actor step; tests compare to autograd)
    @torch.no_grad()
    def activations(self, obs: Tensor, blocks: int = 1) -> "_ActorActivations":
        """Every layer's output for ``obs`` (B, 24); ``.a`` is ``forward(obs)`` (B, 2).

        ``blocks > 1``: the two big decoder layers as batched products over that many blocks of
        output features (:func:`_blocked_linear`), each block on its own thread: the same values
        bit for bit."""
        enc, dec = self.encoder, self.decoder
        # .forward(): the layers without the module calls, whose hook checks cost as much as a
        # small layer's product
        x = self.scale.forward(obs)
        xl, xi = x[:, :N_BAGS], x[:, N_BAGS:]
        e1 = torch.relu_(enc.external[0].forward(xl))
        i1 = torch.relu_(enc.internal[0].forward(xi))
        c = torch.cat([enc.external[2].forward(e1), enc.internal[2].forward(i1)], -1)
        s1 = torch.relu_(enc.state[0].forward(c))
        s2 = enc.state[2].forward(s1)  # state encoding (B, 36)
        if blocks > 1:
            h1 = torch.relu_(_blocked_linear(dec[0], s2, blocks))  # (B, 800)
            h2 = torch.relu_(_blocked_linear(dec[2], h1, blocks))  # (B, 600)
        else:
            h1 = torch.relu_(dec[0].forward(s2))
            h2 = torch.relu_(dec[2].forward(h1))
        a = torch.tanh_(dec[4].forward(h2))  # (B, 2)
        return _ActorActivations(xl, xi, e1, i1, c, s1, s2, h1, h2, a)

    @torch.no_grad()
    def backward_(self, A: "_ActorActivations", grad_a: Tensor, blocks: int = 1) -> None:
        """Set every parameter's ``.grad`` (overwritten, in place where it exists) to the gradient
        of ``sum(grad_a * forward(obs))``, from the activations ``A`` of :meth:`activations` and
        ``grad_a`` (B, 2): the backward pass autograd would run, without its graph. ``blocks``:
        as in :meth:`activations`, for the big layers' weight and input gradients."""
        enc, dec = self.encoder, self.decoder
        dz = grad_a * (1.0 - A.a * A.a)  # tanh'
        dz = _relu_grad(_linear_backward(dec[4], A.h2, dz), A.h2, 0)
        dz = _relu_grad(_linear_backward(dec[2], A.h1, dz, blocks=blocks), A.h1, 0)
        ds2 = _linear_backward(dec[0], A.s2, dz, blocks=blocks)
        dc = _linear_backward(enc.state[0], A.c, _relu_grad(_linear_backward(enc.state[2], A.s1, ds2), A.s1, 0))
        de1 = _relu_grad(_linear_backward(enc.external[2], A.e1, dc[:, :EXT_OUT]), A.e1, 0)
        _linear_backward(enc.external[0], A.xl, de1, need_input_grad=False)
        di1 = _relu_grad(_linear_backward(enc.internal[2], A.i1, dc[:, EXT_OUT:]), A.i1, 0)
        _linear_backward(enc.internal[0], A.xi, di1, need_input_grad=False)


class _ActorActivations(NamedTuple):
    """Saved layer outputs of one actor forward pass, each (B, width)."""

    xl: Tensor  #: scaled lidar bags (20)
    xi: Tensor  #: scaled internal state (4)
    e1: Tensor  #: external encoder hidden (20)
    i1: Tensor  #: internal encoder hidden (4)
    c: Tensor  #: concatenated encodings (18)
    s1: Tensor  #: state encoder hidden (18)
    s2: Tensor  #: state encoding (36)
    h1: Tensor  #: action decoder hidden 1 (800)
    h2: Tensor  #: action decoder hidden 2 (600)
    a: Tensor  #: action (2)


def _write_grad(p: Tensor, op, *args, **kwargs) -> None:
    """``p.grad = op(*args)``, written in place (``out=``) where ``p.grad`` already exists, so that
    gradients that are views of one flat buffer stay views (no allocation, no copy)."""
    if p.grad is None:
        p.grad = op(*args, **kwargs)
    else:
        op(*args, **kwargs, out=p.grad)


def _linear_backward(lin: nn.Linear, x: Tensor, grad_out: Tensor, need_input_grad: bool = True,
                     blocks: int = 1) -> Optional[Tensor]:
    """Manual backward of ``lin(x)``: set ``lin.weight.grad`` (out, in) = grad_out^T x and
    ``lin.bias.grad`` = sum_B grad_out; return the input gradient ``grad_out W`` (B, in) or None.
    ``blocks > 1``: both products as batched products over blocks of their output rows / columns
    (see :func:`_blocked_linear`)."""
    out, inn = lin.weight.shape
    if blocks > 1:  # weight gradient by blocks of W's rows, input gradient by blocks of its columns
        xe = x.expand(blocks, -1, -1)
        g_rows = grad_out.t().reshape(blocks, out // blocks, -1)  # (blocks, out / blocks, B)
        if lin.weight.grad is None:
            lin.weight.grad = torch.empty_like(lin.weight)
        with ThreadCount(blocks):
            torch.bmm(g_rows, xe, out=lin.weight.grad.view(blocks, out // blocks, inn))
    else:
        _write_grad(lin.weight, torch.mm, grad_out.t(), x)
    if lin.bias is not None:
        _write_grad(lin.bias, torch.sum, grad_out, 0)
    if not need_input_grad:
        return None
    if blocks > 1:
        w_cols = lin.weight.view(out, blocks, inn // blocks).transpose(0, 1)  # (blocks, out, in / blocks)
        with ThreadCount(blocks):
            g_in = torch.bmm(grad_out.expand(blocks, -1, -1), w_cols)
        return g_in.transpose(0, 1).reshape(-1, inn)
    return torch.mm(grad_out, lin.weight)


def _blocked_linear(lin: nn.Linear, x: Tensor, blocks: int) -> Tensor:
    """``lin(x)`` (B, out) as one batched product over ``blocks`` blocks of output features, run
    on ``blocks`` threads.

    The same values bit for bit as ``lin(x)`` on one thread: each output is the same sum in the
    same order whatever the blocking, and the batched product gives each block to one thread
    (both MKL's behaviour; tests check it). ``out`` and ``in`` must divide by ``blocks``."""
    out, inn = lin.weight.shape
    w = lin.weight.view(blocks, out // blocks, inn).transpose(1, 2)  # (blocks, in, out / blocks)
    with ThreadCount(blocks):
        y = torch.baddbmm(lin.bias.view(blocks, 1, -1), x.expand(blocks, -1, -1), w)
    return y.transpose(0, 1).reshape(-1, out)


class Critic(nn.Module):
    """One critic C of Table 2: ``(obs (B, 24), a (B, 2)) -> Q (B, 1)``.

    Q-value decoder: ``h = ReLU(fc(s))`` (36 -> 800), then the TFC layer
    ``ReLU(W_s h + W_a a + b_a)`` with ``linear_state`` = W_s (800 -> 600, no bias) and
    ``linear_action`` = W_a, b_a (2 -> 600), then ``out`` (600 -> 1). All weights train.
    """

    def __init__(self, scale_inputs: bool = True) -> None:
        super().__init__()
        self.scale = ObservationScale(scale_inputs)
        self.encoder = StateEncoder()
        self.fc = nn.Linear(STATE_OUT, DEC_1)
        self.linear_state = nn.Linear(DEC_1, DEC_2, bias=False)  # W_s
        self.linear_action = nn.Linear(ACT_DIM, DEC_2)  # W_a, b_a
        self.out = nn.Linear(DEC_2, 1)

    def forward(self, obs: Tensor, act: Tensor) -> Tensor:
        h = F.relu(self.fc(self.encoder(self.scale(obs))))
        tfc = F.relu(self.linear_state(h) + self.linear_action(act))  # TFC
        return self.out(tfc)


# ------------------------------------------------------------------------------ stacked critics
def _transposed_input_grad_from() -> float:
    """``in x out`` from which :meth:`StackedLinear.backward_` takes the input gradient as the
    transposed product ``(W g^T)^T``: 20 000 (the 36 -> 800 and 800 -> 600 layers) where torch runs
    AVX-512 kernels (MKL runs it faster there, measured on a 2.0 GHz Xeon), never elsewhere (1.5x
    slower than ``g W^T`` on an AMD EPYC with AVX2). Both give the same bits (tested)."""
    return 20_000 if torch.backends.cpu.get_cpu_capability().startswith("AVX512") else math.inf


_TRANSPOSED_INPUT_GRAD = _transposed_input_grad_from()


class StackedLinear(nn.Module):
    """``n`` independent Linear layers run as one batched matmul ``y_k = x_k W_k + b_k``.

    ``weight`` (n, in, out) holds member k's ``nn.Linear`` weight *transposed* at index k (this
    layout makes the weight gradient of ``bmm`` contiguous, so no copy when it is accumulated);
    ``bias`` (n, 1, out). Input ``(B, in)`` (the same input for every member) or ``(n, B, in)``;
    output ``(n, B, out)``.
    """

    def __init__(self, n: int, in_features: int, out_features: int, bias: bool = True) -> None:
        super().__init__()
        self.n, self.in_features, self.out_features = n, in_features, out_features
        self.weight = nn.Parameter(torch.empty(n, in_features, out_features))
        self.bias = nn.Parameter(torch.empty(n, 1, out_features)) if bias else None
        with torch.no_grad():  # nn.Linear's own default initialisation, member by member
            for k in range(n):
                self.load_linear(k, nn.Linear(in_features, out_features, bias=bias))

    @torch.no_grad()
    def load_linear(self, k: int, lin: nn.Linear) -> None:
        """Copy ``lin``'s weight and bias into member k."""
        self.weight[k].copy_(lin.weight.T)
        if self.bias is not None:
            self.bias[k, 0].copy_(lin.bias)

    @torch.no_grad()
    def store_linear(self, k: int, lin: nn.Linear) -> None:
        """Copy member k's weight and bias into ``lin``."""
        lin.weight.copy_(self.weight[k].T)
        if lin.bias is not None:
            lin.bias.copy_(self.bias[k, 0])

    def forward(self, x: Tensor, member: Optional[int] = None, add: Optional[Tensor] = None) -> Tensor:
        """``x`` (B, in) or (n, B, in) -> (n, B, out); ``member=k``: member k only, (1, B, out).

        ``add`` (n, B, out), if given, is added to the output in the same kernel (bias ignored);
        the result is written into ``add`` (in place, so no copy of it; autograd allows this since
        no backward needs ``add``'s value).
        """
        w = self.weight if member is None else self.weight[member:member + 1]
        if x.dim() == 2:  # shared input
            x = x.unsqueeze(0).expand(w.shape[0], -1, -1)
        if add is not None:
            return add.baddbmm_(x, w)
        if self.bias is None:
            return torch.bmm(x, w)
        return torch.baddbmm(self.bias if member is None else self.bias[member:member + 1], x, w)

    def backward_(self, x: Tensor, grad_out: Tensor, need_input_grad: bool = True) -> Optional[Tensor]:
        """Manual backward of ``forward(x)`` for all members: set (overwrite) ``weight.grad`` and
        ``bias.grad`` (in place where they exist) from ``x`` (n, B, in) and ``grad_out`` (n, B, out);
        return the input gradient (n, B, in), or None. The same kernels autograd would run."""
        if self.out_features == 1 and self.n > 1 and self.weight.grad is not None:
            # (g^T x), written into the (n, in, 1) gradient as (n, 1, in), the same memory: MKL gives
            # x^T g's bits 8-15x faster this way round (its batched product with one output column is
            # slow: 65 us for the critics' 600 -> 1 layer at B = 42 on an AMD EPYC)
            torch.bmm(grad_out.transpose(1, 2), x, out=self.weight.grad.view(self.n, 1, self.in_features))
        else:
            _write_grad(self.weight, torch.bmm, x.transpose(1, 2), grad_out)
        if self.bias is not None:
            _write_grad(self.bias, torch.sum, grad_out, 1, keepdim=True)
        if not need_input_grad:
            return None
        if self.out_features == 1:
            # a product over one term is one rounded multiply: the same values, without a BLAS call
            return grad_out * self.weight.transpose(1, 2)
        if self.in_features * self.out_features >= _TRANSPOSED_INPUT_GRAD and self.weight.device.type == "cpu":
            # (W g^T)^T: MKL runs this product faster than g W^T on the stored (n, in, out) layout
            # on AVX-512 CPUs (measured there only; elsewhere, GPUs included, the plain product)
            return torch.bmm(self.weight, grad_out.transpose(1, 2)).transpose(1, 2).contiguous()
        return torch.bmm(grad_out, self.weight.transpose(1, 2))

    def extra_repr(self) -> str:
        return f"n={self.n}, in_features={self.in_features}, out_features={self.out_features}, " \
               f"bias={self.bias is not None}"


# Names of the Linear layers of one Critic, in the order of Table 2.
_CRITIC_LAYERS = (
    "encoder.external.0", "encoder.external.2", "encoder.internal.0", "encoder.internal.2",
    "encoder.state.0", "encoder.state.2", "fc", "linear_state", "linear_action", "out",
)


class CriticEnsemble(nn.Module):
    """``n`` independent paper critics (Table 2) with stacked weights.

    ``forward(obs (B, 24), act (B, 2)) -> Q (n, B)``; ``forward(..., member=k) -> Q (1, B)`` runs
    critic k alone. Each layer of :class:`Critic` maps to a :class:`StackedLinear` with the same
    in/out features; attribute names replace dots with underscores (``encoder_external_0``...).
    """

    def __init__(self, n: int = 2, scale_inputs: bool = True) -> None:
        super().__init__()
        self.n = n
        self.scale = ObservationScale(scale_inputs)
        with torch.device("meta"):  # the layer shapes only; no initialisation, no RNG draws
            ref = Critic(scale_inputs)
        for name in _CRITIC_LAYERS:
            lin: nn.Linear = ref.get_submodule(name)
            setattr(self, name.replace(".", "_"),
                    StackedLinear(n, lin.in_features, lin.out_features, bias=lin.bias is not None))

    # -- conversion to / from plain critics
    @classmethod
    def from_critics(cls, critics: Sequence[Critic]) -> "CriticEnsemble":
        """Stack the weights of the given critics (which must share ``scale_inputs``)."""
        ens = CriticEnsemble(len(critics), critics[0].scale.enabled)
        ens.load_critics(critics)
        return ens

    @torch.no_grad()
    def load_critics(self, critics: Sequence[Critic]) -> None:
        """Copy critic k's weights into member k."""
        assert len(critics) == self.n
        for name in _CRITIC_LAYERS:
            layer: StackedLinear = getattr(self, name.replace(".", "_"))
            for k, c in enumerate(critics):
                layer.load_linear(k, c.get_submodule(name))

    @torch.no_grad()
    def member(self, k: int) -> Critic:
        """A standalone :class:`Critic` (a copy, on the same device) with member k's weights."""
        c = Critic(self.scale.enabled).to(self.scale.scale.device)
        for name in _CRITIC_LAYERS:
            layer: StackedLinear = getattr(self, name.replace(".", "_"))
            layer.store_linear(k, c.get_submodule(name))
        return c

    @staticmethod
    @torch.no_grad()
    def join(*ensembles: "CriticEnsemble") -> "CriticEnsemble":
        """One ensemble whose members are those of ``ensembles``, in order, *sharing* their weights:
        afterwards every parameter of every given ensemble is a view of the joint weights, so the
        joint ensemble runs all of them in one batched matmul per layer (TD3: the twin critics and
        their targets, each pair on its own inputs) and stays in step with their updates. Call it
        after moving the ensembles to their device (``.to()`` would replace the views)."""
        first = ensembles[0]
        with torch.device("meta"):  # shapes only: no initialisation, no RNG draws
            joint = CriticEnsemble(sum(e.n for e in ensembles), first.scale.enabled)
        joint.scale = first.scale  # the same module: it follows loaded state dicts
        for name in _CRITIC_LAYERS:
            attr = name.replace(".", "_")
            layer: StackedLinear = getattr(joint, attr)
            parts: list[StackedLinear] = [getattr(e, attr) for e in ensembles]
            for kind in ("weight", "bias"):
                if getattr(layer, kind) is None:
                    continue
                big = nn.Parameter(torch.cat([getattr(p, kind) for p in parts]), requires_grad=False)
                setattr(layer, kind, big)
                start = 0
                for p in parts:
                    getattr(p, kind).data = big[start:start + p.n]
                    start += p.n
        return joint

    # -- evaluation
    def activations(self, obs: Tensor, act: Tensor, member: Optional[int] = None) -> "_CriticActivations":
        """Every layer's output (post-ReLU where the table has a ReLU), all ``(n, B, width)``.

        ``obs`` (B, 24) and ``act`` (B, 2) are shared by the members; (n, B, 24) and (n, B, 2)
        give each member its own."""
        m = member
        n = self.n if m is None else 1
        x = self.scale.forward(obs)  # without the module call
        if x.dim() == 2:
            x = x.unsqueeze(0).expand(n, -1, -1)
        xl, xi = x[..., :N_BAGS], x[..., N_BAGS:]
        ae = act.unsqueeze(0).expand(n, -1, -1) if act.dim() == 2 else act
        e1 = torch.relu_(self.encoder_external_0.forward(xl, m))
        i1 = torch.relu_(self.encoder_internal_0.forward(xi, m))
        c = torch.cat([self.encoder_external_2.forward(e1, m), self.encoder_internal_2.forward(i1, m)], -1)
        s1 = torch.relu_(self.encoder_state_0.forward(c, m))
        s2 = self.encoder_state_2.forward(s1, m)  # state encoding (n, B, 36)
        h = torch.relu_(self.fc.forward(s2, m))  # (n, B, 800)
        # TFC: ReLU(W_s h + W_a a + b_a); the action term is the additive input of W_s's bmm
        t = torch.relu_(self.linear_state.forward(h, m, add=self.linear_action.forward(ae, m)))
        q = self.out.forward(t, m)  # (n, B, 1)
        return _CriticActivations(xl, xi, ae, e1, i1, c, s1, s2, h, t, q)

    def forward(self, obs: Tensor, act: Tensor, member: Optional[int] = None) -> Tensor:
        """Q of every member ``(n, B)`` (or of one member, ``(1, B)``)."""
        return self.activations(obs, act, member).q.squeeze(-1)

    # -- manual gradients (no autograd graph: the TD3 update's hot path; tests compare to autograd)
    @torch.no_grad()
    def td_backward(self, obs: Tensor, act: Tensor, target: Tensor) -> tuple[Tensor, Tensor]:
        """Critic loss ``sum_k mean_B (Q_k(s, a) - y)^2`` and its gradient in every parameter's
        ``.grad`` (overwritten). ``target`` y (B,). Returns ``(loss (), Q (n, B))``."""
        return self.td_backward_from(self.activations(obs, act), target)

    @torch.no_grad()
    def td_backward_from(self, A: "_CriticActivations", target: Tensor) -> tuple[Tensor, Tensor]:
        """:meth:`td_backward` from saved activations ``A``: this ensemble's own forward pass, or
        that of a :meth:`join` whose first ``n`` members are this ensemble's."""
        if A.q.shape[0] != self.n:
            A = _CriticActivations(*(t[:self.n] for t in A))
        d = A.q.squeeze(-1) - target  # (n, B)
        loss = d.square().mean(1).sum()
        dq = d.mul(2.0 / d.shape[1]).unsqueeze(-1)  # dL/dQ (n, B, 1)
        dt = _relu_grad(self.out.backward_(A.t, dq), A.t, 0)
        self.linear_action.backward_(A.ae, dt, need_input_grad=False)
        dh = _relu_grad(self.linear_state.backward_(A.h, dt), A.h, 0)
        ds1 = _relu_grad(self.encoder_state_2.backward_(A.s1, self.fc.backward_(A.s2, dh)), A.s1, 0)
        dc = self.encoder_state_0.backward_(A.c, ds1)
        de1 = _relu_grad(self.encoder_external_2.backward_(A.e1, dc[..., :EXT_OUT]), A.e1, 0)
        self.encoder_external_0.backward_(A.xl, de1, need_input_grad=False)
        di1 = _relu_grad(self.encoder_internal_2.backward_(A.i1, dc[..., EXT_OUT:]), A.i1, 0)
        self.encoder_internal_0.backward_(A.xi, di1, need_input_grad=False)
        return loss, A.q.squeeze(-1)

    @torch.no_grad()
    def action_gradient(self, obs: Tensor, act: Tensor, member: int = 0) -> tuple[Tensor, Tensor]:
        """Critic ``member``'s ``Q(s, a)`` (B,) and ``dQ/da`` (B, 2); no parameter gradients."""
        A = self.activations(obs, act, member)
        w_out = self.out.weight[member:member + 1].transpose(1, 2)  # (1, 1, 600)
        dt = _relu_grad(w_out.expand_as(A.t), A.t, 0)
        da = torch.bmm(dt, self.linear_action.weight[member:member + 1].transpose(1, 2))
        return A.q[0, :, 0], da[0]


_relu_grad = torch.ops.aten.threshold_backward  #: (grad, relu output, 0) -> grad where output > 0


class _CriticActivations(NamedTuple):
    """Saved layer outputs of one critic-ensemble forward pass, each (n, B, width)."""

    xl: Tensor  #: scaled lidar bags (20)
    xi: Tensor  #: scaled internal state (4)
    ae: Tensor  #: action (2)
    e1: Tensor  #: external encoder hidden (20)
    i1: Tensor  #: internal encoder hidden (4)
    c: Tensor  #: concatenated encodings (18)
    s1: Tensor  #: state encoder hidden (18)
    s2: Tensor  #: state encoding (36)
    h: Tensor  #: Q-decoder hidden (800)
    t: Tensor  #: TFC output (600)
    q: Tensor  #: Q (1)


class TwinCritic(CriticEnsemble):
    """The two critics of TD3: ``forward -> (2, B)``; :meth:`q1`, :meth:`q2` give ``(B,)``."""

    def __init__(self, scale_inputs: bool = True) -> None:
        super().__init__(2, scale_inputs)

    @classmethod
    def from_critics(cls, critics: Sequence[Critic]) -> "TwinCritic":
        ens = cls(critics[0].scale.enabled)
        ens.load_critics(critics)
        return ens

    def q1(self, obs: Tensor, act: Tensor) -> Tensor:
        """Critic 1's Q ``(B,)`` (critic 1 alone: the cheap path for the actor loss)."""
        return self.forward(obs, act, member=0)[0]

    def q2(self, obs: Tensor, act: Tensor) -> Tensor:
        """Critic 2's Q ``(B,)``."""
        return self.forward(obs, act, member=1)[0]
