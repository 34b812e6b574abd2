"""TD3 (Fujimoto et al. 2018) and DDPG over the networks of Tables 1-2 (section 4; docs/paper.md, "Replay buffers and training"), in closed form.

This is the fast path of ``agent.network: paper``: the update of
:class:`expertnav.core.agents.autograd.AutogradTD3` (the algorithm written plainly, for any
networks), with every gradient of these exact layers written out by hand
(``tests/core/agents/test_autograd.py`` checks the two agree, update for update).

One update (batch of B transitions, actions in actor space ``[-1, 1]^2``):

- target action ``a' = clip(A'(s') + clip(eps, -c, c), -1, 1)``, ``eps ~ N(0, sigma^2)``
  (target policy smoothing; TD3 only, ``sigma = policy_noise``, ``c = noise_clip``);
- target ``y = r + gamma^m (1 - d) min_k C'_k(s', a')`` (clipped double Q; DDPG has one critic;
  m = the batch's ``horizon``, 1 for the paper's one-step transitions, see :mod:`expertnav.core.nstep`);
- critic loss ``sum_k mean_B (C_k(s, a) - y)^2``;
- every ``policy_delay`` updates (TD3; DDPG: every update): actor loss ``-mean_B C_1(s, A(s))``
  with the critics frozen, then the soft target update ``theta' <- (1 - tau) theta' + tau theta``.

Speed (the update is the CPU training bottleneck; ``expertnav bench train`` measures it):

- the critics are stacked into one batched module
  (:class:`~expertnav.core.agents.networks.CriticEnsemble`: one ``bmm`` per layer for both), and they
  share per-layer weight tensors with their targets (``CriticEnsemble.join``), so that
  ``C_k(s, a)`` and ``C'_k(s', a')`` are one forward pass of four members;
- every gradient is computed in closed form (``CriticEnsemble.td_backward_from``,
  ``action_gradient`` for the actor step, where the critic weights get no gradient, and
  ``Actor.backward_``): the kernels autograd would run, without its graph, written in place;
- :class:`FastAdam` calls the fused Adam kernel directly; the actor's parameters and gradients
  live in one flat tensor each, so its Adam step and soft update are one kernel call, and the
  critics' soft update is one ``_foreach_lerp_``;
- :meth:`OffPolicyAgent.update_many` (the trainer's call, the updates of one env step): the target
  networks change only in the soft update, so the updates up to each actor step get their TD
  targets from one pass of the targets over all their batches (bit for bit the same result);
- on actor steps, the critics' soft update runs right after their Adam step, while their new
  weights are still in cache (the actor step reads the critics, never their targets, so the result
  is the same);
- one host sync per :meth:`~OffPolicyAgent.update_many` for the logged stats;
- ``torch.set_flush_denormal(True)``: denormal numbers in Adam's state otherwise halve the speed
  after a few thousand updates;
- ``AgentConfig.parallel_threads`` (default 2, :mod:`expertnav.core.agents.threads`): the Adam steps
  and soft updates (elementwise) and the critics' batched products over two or more members
  (each member's product on one thread) run on that many threads, and the actor's two big layers
  as products batched over two blocks of output features on two threads; all of them give the
  one-thread results bit for bit. The rest stays on ``torch.get_num_threads()``.
"""

from __future__ import annotations

import contextlib
import copy
from typing import Any, ContextManager, Mapping, Optional, Sequence

import numpy as np
import torch
from torch import Tensor

from expertnav.core.agents.networks import Actor, CriticEnsemble, TwinCritic
from expertnav.core.agents.threads import ThreadCount, parallel_threads
from expertnav.core.config import AgentConfig
from expertnav.core.constants import ACT_DIM, OBS_DIM

Batch = Mapping[str, Any]  #: obs (B,24), act (B,2), rew (B,), next_obs (B,24), done (B,): arrays or tensors


def _zeros_aligned_at(length: int, at: int, like: Tensor) -> Tensor:
    """A 1-D zero tensor of ``length`` elements (``like``'s dtype and device) whose element ``at``
    starts a 64-byte cache line: a view into a slightly larger buffer."""
    per_line = max(1, 64 // like.element_size())
    buf = torch.zeros(length + per_line, dtype=like.dtype, device=like.device)
    start = -(buf.data_ptr() // like.element_size() + at) % per_line
    return buf[start:start + length]


def _largest_offset(params: Sequence[Tensor]) -> int:
    """Where the largest of ``params`` starts in their concatenation."""
    sizes = [p.numel() for p in params]
    return sum(sizes[:sizes.index(max(sizes))])


def _pieces(flat: Tensor, params: Sequence[Tensor]) -> list[Tensor]:
    """``flat`` cut into consecutive views shaped like ``params``, in their order."""
    return [piece.view_as(p) for piece, p in zip(flat.split([p.numel() for p in params]), params)]


def flatten_parameters(module: torch.nn.Module) -> Tensor:
    """Move ``module``'s parameters into one contiguous 1-D tensor and return it.

    Each parameter becomes a view of the returned tensor (same values, order of
    ``module.parameters()``), so one ``lerp_`` over two such tensors soft-updates a whole network.
    The tensor is placed so that its largest parameter starts on a cache line, as its gradient does
    in :func:`flatten_gradients` (the actor's 600 x 800 weight gradient, written across cache lines,
    took 13-54% longer on an AMD EPYC); the layout, and so every elementwise kernel's
    result, is the same wherever it starts. Call after moving the module to its device (``.to()``
    would replace the views).
    """
    params = list(module.parameters())
    flat = _zeros_aligned_at(sum(p.numel() for p in params), _largest_offset(params), params[0])
    for p, piece in zip(params, _pieces(flat, params)):
        piece.copy_(p.detach())
        p.data = piece
    return flat


def flatten_gradients(module: torch.nn.Module, flat: Tensor) -> Tensor:
    """Give ``module``'s parameters (flattened into ``flat`` by :func:`flatten_parameters`)
    gradients that are views of one zero tensor shaped like ``flat`` (its largest parameter's on a
    cache line); set it as ``flat.grad`` and return it. The manual backward passes write into these
    views in place, so one optimizer step over ``flat`` updates the whole network."""
    params = list(module.parameters())
    grad = _zeros_aligned_at(flat.numel(), _largest_offset(params), flat)
    for p, piece in zip(params, _pieces(grad, params)):
        p.grad = piece
    flat.grad = grad
    return grad


def flat_adam_state(state: Mapping[str, Any]) -> dict[str, Any]:
    """An Adam ``state_dict`` over a network's parameters, one entry per parameter (checkpoints
    before the flat optimizer), as the ``state_dict`` of the same Adam over their concatenation
    (:func:`flatten_parameters`): moments concatenated in parameter order, the step shared."""
    ids = state["param_groups"][0]["params"]
    if len(ids) == 1:
        return dict(state)
    group = {**state["param_groups"][0], "params": [0]}
    per_param = state["state"]
    out: dict[str, Any] = {"state": {}, "param_groups": [group]}
    if per_param:
        out["state"][0] = {
            "step": per_param[ids[0]]["step"],
            "exp_avg": torch.cat([per_param[i]["exp_avg"].reshape(-1) for i in ids]),
            "exp_avg_sq": torch.cat([per_param[i]["exp_avg_sq"].reshape(-1) for i in ids]),
        }
    return out


class FastAdam:
    """Adam whose step calls PyTorch's fused Adam kernel directly on cached tensor lists.

    The same arithmetic as ``torch.optim.Adam(fused=True).step()`` (same kernel, same arguments)
    without its per-call Python work (hooks, grouping by device), which costs about a tenth of a
    whole TD3 update at batch 42 on a CPU. All parameters step together, so their step counts are
    equal: one private counter is incremented per step (not one per parameter) and passed for each
    of them; the wrapped optimizer's per-parameter counts are written from it whenever its state is
    read (:attr:`state`, :meth:`state_dict`). It wraps a ``torch.optim.Adam`` that owns the
    state, so ``state_dict`` / ``load_state_dict`` are torch's. Falls back to ``torch.optim.Adam``
    steps (foreach) where the fused kernel is missing.
    """

    def __init__(self, params, lr: float) -> None:
        params = list(params)
        self.direct = hasattr(torch, "_fused_adam_")
        try:
            self.opt = torch.optim.Adam(params, lr=lr, fused=True)
        except (RuntimeError, ValueError, TypeError):  # no fused kernel for this device / build
            self.opt = torch.optim.Adam(params, lr=lr, foreach=True)
            self.direct = False
        self.params = params
        #: (step counter, its list for the kernel, exp_avgs, exp_avg_sqs) once the state exists
        self._state: Optional[tuple[Tensor, list[Tensor], list[Tensor], list[Tensor]]] = None

    def _sync_steps(self) -> None:
        """Write the private step counter into the wrapped optimizer's per-parameter state."""
        if self._state is not None:
            for p in self.params:
                self.opt.state[p]["step"].copy_(self._state[0])

    @property
    def state(self):
        """The wrapped optimizer's per-parameter state."""
        self._sync_steps()
        return self.opt.state

    @property
    def param_groups(self) -> list[dict]:
        return self.opt.param_groups

    def zero_grad(self) -> None:
        for p in self.params:
            p.grad = None

    def step(self) -> None:
        if not self.direct or self._state is None:
            # the first step creates the state: as normal tensors even inside an inference_mode update
            # (inference tensors could not be updated, saved and reloaded outside of one)
            with torch.inference_mode(False):
                self.opt.step()
                if self.direct:
                    st = self.opt.state
                    step = st[self.params[0]]["step"].clone()
                    self._state = (step, [step] * len(self.params), [st[p]["exp_avg"] for p in self.params],
                                   [st[p]["exp_avg_sq"] for p in self.params])
            return
        g = self.opt.param_groups[0]
        beta1, beta2 = g["betas"]
        step, steps, exp_avgs, exp_avg_sqs = self._state
        step.add_(1)
        torch._fused_adam_(self.params, [p.grad for p in self.params], exp_avgs, exp_avg_sqs, [], steps,
                           amsgrad=False, lr=g["lr"], beta1=beta1, beta2=beta2,
                           weight_decay=g["weight_decay"], eps=g["eps"], maximize=False,
                           grad_scale=None, found_inf=None)

    def state_dict(self) -> dict[str, Any]:
        self._sync_steps()
        return self.opt.state_dict()

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.opt.load_state_dict(state)
        self._state = None  # the state tensors were replaced


class OffPolicyAgent:
    """Deterministic actor-critic agent; subclasses fix the critic count, smoothing and delay.

    Attributes: ``actor`` (:class:`Actor`), ``critic`` (:class:`CriticEnsemble` of
    ``n_critics``), their targets ``actor_target``, ``critic_target``, optimizers ``actor_opt``,
    ``critic_opt``, and ``updates`` (critic updates done so far).
    """

    n_critics: int = 2
    smoothing: bool = True
    algo: str = "td3"

    def __init__(self, cfg: AgentConfig, seed: int = 0) -> None:
        torch.set_flush_denormal(True)  # no-op where unsupported
        self.cfg = cfg
        self.seed = int(seed)
        self.device = torch.device(cfg.device)
        if self.device.type == "cuda" and not torch.cuda.is_available():
            raise RuntimeError("AgentConfig.device is 'cuda' but torch sees no CUDA device")
        self.policy_delay = self._policy_delay(cfg)
        self.threads = parallel_threads(cfg)  #: for the thread-count-independent parts of an update
        self.actor_blocks = 2 if self.threads >= 2 else 1  #: Actor.activations / backward_ blocks
        with torch.random.fork_rng(devices=[]):  # same initial weights on every device
            torch.manual_seed(self.seed)
            actor = Actor(cfg.scale_inputs)
            critic = TwinCritic(cfg.scale_inputs) if self.n_critics == 2 else \
                CriticEnsemble(self.n_critics, cfg.scale_inputs)
        self.actor = actor.to(self.device)
        self.critic = critic.to(self.device)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.noise_rng = torch.Generator(device=self.device)
        self.noise_rng.manual_seed(self.seed + 1)
        self.updates = 0
        # the actor and its target: each one flat vector (soft update = one lerp_); one Adam over
        # the actor's (Adam is elementwise: per-parameter Adam's arithmetic in one kernel call)
        self._actor_flat = (flatten_parameters(self.actor_target), flatten_parameters(self.actor))
        flatten_gradients(self.actor, self._actor_flat[1])
        self.actor_opt = FastAdam([self._actor_flat[1]], cfg.actor_lr)
        # the critics and their targets share per-layer weights (n online members, then n target
        # members), so that C_k(s, a) and C'_k(s', a') run as one batched matmul per layer
        self._critic_pair = CriticEnsemble.join(self.critic, self.critic_target)
        self._critic_params = (list(self.critic_target.parameters()), list(self.critic.parameters()))
        for p in self.critic.parameters():  # written in place by every update (normal tensors, see update_many)
            p.grad = torch.zeros_like(p)
        self.critic_opt = FastAdam(self.critic.parameters(), cfg.critic_lr)

    def _policy_delay(self, cfg: AgentConfig) -> int:
        if cfg.policy_delay < 1:
            raise ValueError(f"policy_delay must be >= 1, got {cfg.policy_delay}")
        return cfg.policy_delay

    def _parallel(self, members: Optional[int] = None) -> ContextManager:
        """``with`` context: :attr:`threads` threads for elementwise work (``members=None``) or
        for the critics' batched products over ``members`` members (each member on one thread,
        so at most ``members`` threads; one member stays on the current count)."""
        n = self.threads if members is None else min(self.threads, members)
        return ThreadCount(n) if n > 1 else contextlib.nullcontext()

    # --------------------------------------------------------------------------- acting
    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic actor output: obs ``(N, 24)`` (or ``(24,)``) -> a ``(N, 2)`` in [-1, 1]."""
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)
        single = x.dim() == 1
        a = self.actor(x.reshape(-1, OBS_DIM)).cpu().numpy()
        return a[0] if single else a

    # --------------------------------------------------------------------------- learning
    def _tensors(self, batch: Batch) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor, Optional[Tensor]]:
        on_cpu = self.device.type == "cpu"  # .to() would be a no-op, at the cost of a call

        def t(key: str, shape: tuple[int, ...]) -> Tensor:
            v = batch[key]
            v = torch.from_numpy(np.ascontiguousarray(v, dtype=np.float32)) if isinstance(v, np.ndarray) \
                else torch.as_tensor(v, dtype=torch.float32)
            return (v if on_cpu else v.to(self.device, non_blocking=True)).reshape(shape)

        horizon = batch.get("horizon")
        if isinstance(horizon, np.ndarray) and bool((horizon == 1).all()):
            horizon = None  # one-step batch: the plain gamma
        return (t("obs", (-1, OBS_DIM)), t("act", (-1, ACT_DIM)), t("rew", (-1,)),
                t("next_obs", (-1, OBS_DIM)), t("done", (-1,)), None if horizon is None else t("horizon", (-1,)))

    def update(self, batch: Batch) -> dict[str, Optional[float]]:
        """One critic update (and, on schedule, one actor and target update).

        Returns ``critic_loss``, ``actor_loss`` (None when the actor did not update), ``q_mean``
        and ``q_max`` (critic 1's Q(s, a) over the batch), ``target_q_mean``, ``target_q_max``
        (the TD target y over the batch).
        """
        return self.update_many([batch])[0]

    def update_many(self, batches: Sequence[Batch]) -> list[dict[str, Optional[float]]]:
        """``len(batches)`` consecutive updates: bit for bit :meth:`update` on each in turn, but
        the updates up to each actor step share the target networks (only the soft update changes
        them), so their TD targets y come from one pass of the targets over all their batches."""
        # inference_mode, not just no_grad: nothing here is differentiated, and skipping autograd's
        # dispatch (version counters, view tracking) saves ~15% of the per-op cost, which is about a
        # fifth of an update at batch 42 on a CPU; every tensor created here stays inside, and the
        # state that outlives the call (weights, gradients, Adam moments) is normal tensors
        # updated in place
        with torch.inference_mode():
            return self._update_many(batches)

    def _update_many(self, batches: Sequence[Batch]) -> list[dict[str, Optional[float]]]:
        pending = []
        i = 0
        while i < len(batches):
            g = min(len(batches) - i, self.policy_delay - self.updates % self.policy_delay)
            group = [self._tensors(b) for b in batches[i:i + g]]
            n = self.n_critics
            if g == 1:  # C_k(s, a) and C'_k(s', a') in one joint pass of the critics and targets
                obs, act, rew, next_obs, done, horizon = group[0]
                inputs = self._joint_inputs(obs, act, next_obs)
                with self._parallel(2 * n):
                    acts = self._critic_pair.activations(*inputs)
                y = self._bellman(acts.q[n:, :, 0], rew, done, horizon)
                with self._parallel(n):
                    td = self.critic.td_backward_from(acts, y)
                pending.append(self._learn(obs, y, td))
            else:
                for (obs, act, *_), y in zip(group, self._targets(group)):
                    with self._parallel(n):
                        td = self.critic.td_backward(obs, act, y)
                    pending.append(self._learn(obs, y, td))
            i += g
        vals = torch.stack([t for stats, _ in pending for t in stats]).view(-1, 6).tolist()  # one host sync
        return [_info(v, actor_updated) for v, (_, actor_updated) in zip(vals, pending)]

    @torch.no_grad()
    def _smoothed_target_actions(self, next_obs: Tensor, sizes: Sequence[int]) -> Tensor:
        """``a' = clip(A'(s') + clip(eps, -c, c), -1, 1)`` (B, 2) for next_obs (B, 24), the noise
        drawn batch by batch (``sizes``), as single updates draw it; DDPG: ``A'(s')``."""
        a_next = self.actor_target.activations(next_obs, self.actor_blocks).a  # forward(), no module calls
        if self.smoothing:  # target policy smoothing, in actor space
            eps = torch.cat([torch.randn((b, ACT_DIM), generator=self.noise_rng, device=self.device)
                             for b in sizes])
            eps = (eps * self.cfg.policy_noise).clamp_(-self.cfg.noise_clip, self.cfg.noise_clip)
            a_next = (a_next + eps).clamp_(-1.0, 1.0)
        return a_next

    def _joint_inputs(self, obs: Tensor, act: Tensor, next_obs: Tensor) -> tuple[Tensor, Tensor]:
        """Per-member inputs of the joint critic pass: (s, a) for the n critics, (s', a') for the
        n targets: ``(2n, B, 24)`` and ``(2n, B, 2)``."""
        n = self.n_critics
        a_next = self._smoothed_target_actions(next_obs, [next_obs.shape[0]])
        return (torch.cat([obs.expand(n, -1, -1), next_obs.expand(n, -1, -1)]),
                torch.cat([act.expand(n, -1, -1), a_next.expand(n, -1, -1)]))

    @torch.no_grad()
    def _targets(self, group: Sequence[tuple]) -> list[Tensor]:
        """TD targets y (B,) of each batch of ``group`` (the tensors of :meth:`_tensors`), from one
        pass of the target networks over all of their next observations."""
        sizes = [t[3].shape[0] for t in group]
        next_obs = torch.cat([t[3] for t in group])
        a_next = self._smoothed_target_actions(next_obs, sizes)
        with self._parallel(self.n_critics):
            q_next = self.critic_target(next_obs, a_next)  # (n, G B)
        return [self._bellman(q, rew, done, horizon) for q, (_, _, rew, _, done, horizon)
                in zip(q_next.split(sizes, dim=1), group)]

    def _bellman(self, q_next: Tensor, rew: Tensor, done: Tensor, horizon: Optional[Tensor]) -> Tensor:
        """``y = r + gamma^m (1 - d) min_k C'_k(s', a')`` from the targets' Q (n, B)."""
        q_min = q_next.amin(0) if q_next.shape[0] > 1 else q_next[0]  # clipped double Q
        discount = self.cfg.discount if horizon is None else torch.pow(self.cfg.discount, horizon)
        return rew + discount * (1.0 - done) * q_min  # Bellman target (n-step: gamma^m)

    def _learn(self, obs: Tensor, y: Tensor, td: tuple[Tensor, Tensor]) -> tuple[list[Tensor], bool]:
        """The rest of one update, once the critic gradients ``td`` = (loss, Q (n, B)) of
        ``sum_k mean_B (C_k(s, a) - y)^2`` are in the parameters' ``.grad`` (closed form, written
        over the previous ones, so no zero_grad): the critic step, then on schedule the actor step
        and the soft update. Returns the update's six stats (:func:`_info`) as 0-d tensors (the
        host reads them once per :meth:`update_many`) and whether the actor updated."""
        self.updates += 1
        critic_loss, q = td
        actor_updated = self.updates % self.policy_delay == 0
        with self._parallel():
            self.critic_opt.step()
            if actor_updated:  # now, while the critics' new weights are in cache (module docstring)
                self._soft_update_critics()

        q1 = q[0]
        stats = [critic_loss, q1.mean(), q1.amax(), y.mean(), y.amax()]
        if actor_updated:
            # actor loss -mean_B C_1(s, A(s)): dQ_1/da from the critic (its weights get no
            # gradient), then backpropagated through the actor, both in closed form
            acts = self.actor.activations(obs, self.actor_blocks)
            q_pi, dq_da = self.critic.action_gradient(obs, acts.a, member=0)
            self.actor.backward_(acts, dq_da.mul_(-1.0 / obs.shape[0]), self.actor_blocks)
            with self._parallel():
                self.actor_opt.step()
                self._soft_update_actor()
            stats.append(-q_pi.mean())
        else:
            stats.append(critic_loss)  # a placeholder: no actor loss
        return stats, actor_updated

    @torch.no_grad()
    def soft_update(self) -> None:
        """theta' <- theta' + tau (theta - theta') for both targets (Polyak averaging)."""
        self._soft_update_actor()
        self._soft_update_critics()

    def _soft_update_actor(self) -> None:
        self._actor_flat[0].lerp_(self._actor_flat[1], self.cfg.tau)

    def _soft_update_critics(self) -> None:
        torch._foreach_lerp_(*self._critic_params, self.cfg.tau)

    # --------------------------------------------------------------------------- checkpoints
    def state_dict(self) -> dict[str, Any]:
        """A snapshot (deep copy) of networks, targets, optimizers, update counter and noise RNG."""
        return {
            "algo": self.algo,
            # cloned, each tensor on its own: the parameters are views of shared (flat / joint)
            # tensors, and a snapshot of one network must not carry the others' storage
            **{name: {k: v.clone() for k, v in getattr(self, name).state_dict().items()}
               for name in ("actor", "critic", "actor_target", "critic_target")},
            # an optimizer's state_dict refers to its live state tensors
            **copy.deepcopy({"actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict()}),
            "updates": self.updates,
            "noise_rng": self.noise_rng.get_state(),  # a new tensor
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`state_dict`; later updates match the saved agent's bit for bit."""
        if state.get("algo", self.algo) != self.algo:
            raise ValueError(f"checkpoint is for {state['algo']!r}, this agent is {self.algo!r}")
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.actor_target.load_state_dict(state["actor_target"])
        self.critic_target.load_state_dict(state["critic_target"])
        self.actor_opt.load_state_dict(flat_adam_state(state["actor_opt"]))
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.updates = int(state["updates"])
        self.noise_rng.set_state(state["noise_rng"].cpu())


def _info(vals: Sequence[float], actor_updated: bool) -> dict[str, Optional[float]]:
    """One update's stats by name, from the six values of :meth:`OffPolicyAgent._learn`."""
    return {
        "critic_loss": vals[0],
        "actor_loss": vals[5] if actor_updated else None,
        "q_mean": vals[1],
        "q_max": vals[2],
        "target_q_mean": vals[3],
        "target_q_max": vals[4],
    }


class TD3(OffPolicyAgent):
    """TD3: twin critics, target policy smoothing, policy delay ``cfg.policy_delay``."""

    n_critics, smoothing, algo = 2, True, "td3"


class DDPG(OffPolicyAgent):
    """DDPG: one critic, no target smoothing, actor and targets updated every step."""

    n_critics, smoothing, algo = 1, False, "ddpg"

    def _policy_delay(self, cfg: AgentConfig) -> int:
        return 1
