"""TD3 and DDPG written plainly with autograd, for any actor and critic ``nn.Module``.

TD3 is Algorithm 1 of Fujimoto, van Hoof & Meger, "Addressing Function Approximation Error in
Actor-Critic Methods" (ICML 2018); DDPG is the same update with one critic, no target policy
smoothing and no delay. The actor maps ``obs (B, 24)`` to ``a (B, 2)`` in ``[-1, 1]``; a critic maps
``(obs, a)`` to ``Q (B, 1)``. This is the agent of ``agent.network`` other than 'paper'; the paper's
networks of Tables 1-2 get the closed-form agent of :mod:`expertnav.core.agents.td3`, which computes
the same update (``tests/core/agents/test_autograd.py`` compares them update for update).

The API is the closed-form agent's, so the trainer and the benches use either: ``act``, ``update``,
``update_many``, ``state_dict`` / ``load_state_dict``, ``updates``, and the batch dict (``obs``,
``act``, ``rew``, ``next_obs``, ``done``, optional ``horizon`` m of n-step targets, see
:mod:`expertnav.core.nstep`, and optional ``extra``, the rows from the expert buffer E).

Two levers not in the paper, both off by default (then the update is the one above, bit for bit):
``AgentConfig.bc_alpha`` adds TD3+BC's behaviour cloning on E's rows to the actor's loss
(optionally behind DDPGfD's Q-filter, ``bc_q_filter``), and ``target_networks: false`` takes the
TD target from the online networks (CrossQ-like: no target networks, no soft update).
"""

from __future__ import annotations

import copy
from typing import Any, Mapping, Optional, Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from expertnav.core.config import AgentConfig, to_dict
from expertnav.core.constants import ACT_DIM, OBS_DIM

Batch = Mapping[str, Any]  #: obs (B,24), act (B,2), rew (B,), next_obs (B,24), done (B,) [, horizon, extra (B,)]


class AutogradTD3:
    """TD3: twin critics ``C_1, C_2``, target policy smoothing, actor and targets every
    ``policy_delay`` critic updates. ``critics`` holds ``n_critics`` independently initialised
    modules; the targets start as copies of the online networks."""

    n_critics, smoothing, delayed, algo = 2, True, True, "td3"

    def __init__(self, actor: nn.Module, critics: Sequence[nn.Module], cfg: AgentConfig, seed: int = 0) -> None:
        if len(critics) != self.n_critics:
            raise ValueError(f"{self.algo} takes {self.n_critics} critic(s), got {len(critics)}")
        torch.set_flush_denormal(True)  # as the closed-form agent: Adam's state slows down otherwise
        self.cfg, self.device = cfg, torch.device(cfg.device)
        if self.device.type == "cuda" and not torch.cuda.is_available():
            raise RuntimeError("AgentConfig.device is 'cuda' but torch sees no CUDA device")
        self.policy_delay = cfg.policy_delay if self.delayed else 1  # d of Algorithm 1
        self.actor = actor.to(self.device)  # A (phi)
        self.critics = nn.ModuleList(critics).to(self.device)  # C_k (theta_k)
        if cfg.target_networks:
            self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)  # A' (phi')
            self.critics_target = copy.deepcopy(self.critics).requires_grad_(False)  # C'_k (theta'_k)
        else:  # no target networks: A' = A, C'_k = C_k (read under no_grad)
            self.actor_target, self.critics_target = self.actor, self.critics
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr)
        self.critic_opt = torch.optim.Adam(self.critics.parameters(), lr=cfg.critic_lr)
        self.noise_rng = torch.Generator(device=self.device)  # the smoothing noise eps
        self.noise_rng.manual_seed(int(seed) + 1)
        self.updates = 0  #: critic updates so far

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic actor output: obs ``(N, 24)`` (or ``(24,)``) -> a ``(N, 2)`` in [-1, 1]."""
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)
        a = self.actor(x.reshape(-1, OBS_DIM)).cpu().numpy()
        return a[0] if x.dim() == 1 else a

    def update(self, batch: Batch) -> dict[str, Optional[float]]:
        """One critic update and, every ``policy_delay``-th, one actor and target update."""
        cfg = self.cfg
        s, a, r, s2, d, m, e = self._tensors(batch)
        self.updates += 1

        with torch.no_grad():
            # target policy smoothing (TD3 section 5.3): a' = clip(A'(s') + clip(eps, -c, c), -1, 1),
            # eps ~ N(0, sigma^2), in actor space
            a2 = self.actor_target(s2)
            if self.smoothing:
                eps = torch.randn(a2.shape, generator=self.noise_rng, device=self.device) * cfg.policy_noise
                a2 = (a2 + eps.clamp(-cfg.noise_clip, cfg.noise_clip)).clamp(-1.0, 1.0)
            # clipped double Q (TD3 section 4.2): y = r + gamma^m (1 - d) min_k C'_k(s', a')
            q2 = torch.stack([C_t(s2, a2) for C_t in self.critics_target]).amin(0)
            gamma = cfg.discount if m is None else cfg.discount ** m  # n-step targets: gamma^m
            y = r + gamma * (1.0 - d) * q2

        # critic step (Algorithm 1): minimise sum_k mean_B (C_k(s, a) - y)^2
        q = [C(s, a) for C in self.critics]
        critic_loss = sum(F.mse_loss(q_k, y) for q_k in q)
        self.critic_opt.zero_grad()
        critic_loss.backward()
        self.critic_opt.step()

        actor_loss = None
        if self.updates % self.policy_delay == 0:
            # delayed policy update (TD3 section 5.2): the deterministic policy gradient through
            # C_1, ascending mean_B C_1(s, A(s)) (Silver et al. 2014)
            pi = self.actor(s)
            q_pi = self.critics[0](s, pi)
            if cfg.bc_alpha is None:
                actor_loss = -q_pi.mean()
            else:
                actor_loss = self.bc_actor_loss(s, a, e, pi, q_pi)
            self.actor_opt.zero_grad()
            actor_loss.backward()
            self.actor_opt.step()
            if cfg.target_networks:
                # Polyak averaging of the targets (section 5.2): theta' <- theta' + tau (theta - theta')
                self._soft_update(self.actor, self.actor_target)
                self._soft_update(self.critics, self.critics_target)

        return {"critic_loss": critic_loss.item(),
                "actor_loss": None if actor_loss is None else actor_loss.item(),
                "q_mean": q[0].mean().item(), "q_max": q[0].max().item(),  # critic 1's Q(s, a)
                "target_q_mean": y.mean().item(), "target_q_max": y.max().item()}

    def bc_actor_loss(self, s: Tensor, a: Tensor, e: Optional[Tensor], pi: Tensor, q_pi: Tensor) -> Tensor:
        """TD3+BC's actor loss (Fujimoto & Gu 2021, eq 3) with the cloning on the expert rows ``e``
        (B, 1) bool only: ``-lambda mean_B Q_1(s, pi) + sum_E |pi - a|^2 / |E|``, ``lambda = alpha /
        mean_B |Q_1(s, pi)|`` (held constant); with ``bc_q_filter`` an expert row counts only where
        ``Q_1(s, a) > Q_1(s, pi)`` (DDPGfD). ``s`` (B, 24), ``a``, ``pi`` (B, 2), ``q_pi`` (B, 1)."""
        lam = self.cfg.bc_alpha / q_pi.abs().mean().detach().clamp_min(1e-6)
        loss = -lam * q_pi.mean()
        if e is None or not bool(e.any()):
            return loss
        keep = e
        if self.cfg.bc_q_filter:
            with torch.no_grad():
                keep = e & (self.critics[0](s, a) > q_pi)
        sq = ((pi - a) ** 2).sum(1, keepdim=True) * keep
        return loss + sq.sum() / e.sum()

    def update_many(self, batches: Sequence[Batch]) -> list[dict[str, Optional[float]]]:
        """:meth:`update` on each batch in turn (the trainer's call, the updates of one env step)."""
        return [self.update(b) for b in batches]

    @torch.no_grad()
    def _soft_update(self, net: nn.Module, target: nn.Module) -> None:
        for p, p_t in zip(net.parameters(), target.parameters()):
            p_t.lerp_(p, self.cfg.tau)

    def _tensors(self, batch: Batch) -> tuple[Optional[Tensor], ...]:
        """The batch as float32 tensors on the device: s, a (B, 24 / 2); r, d, m columns (B, 1)
        (m None without a ``horizon``); e (B, 1) bool, the expert rows (None without ``extra``)."""
        def t(key: str, width: int) -> Tensor:
            return torch.as_tensor(batch[key], dtype=torch.float32, device=self.device).reshape(-1, width)

        m = t("horizon", 1) if batch.get("horizon") is not None else None
        e = batch.get("extra")
        e = None if e is None else torch.as_tensor(e, dtype=torch.bool, device=self.device).reshape(-1, 1)
        return t("obs", OBS_DIM), t("act", ACT_DIM), t("rew", 1), t("next_obs", OBS_DIM), t("done", 1), m, e

    def state_dict(self) -> dict[str, Any]:
        """A snapshot (deep copy) of networks, targets, optimizers, update counter and noise RNG."""
        return copy.deepcopy({
            "algo": self.algo, "network": to_dict(self.cfg.network),
            "actor": self.actor.state_dict(), "critic": self.critics.state_dict(),
            "actor_target": self.actor_target.state_dict(), "critic_target": self.critics_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
            "updates": self.updates, "noise_rng": self.noise_rng.get_state(),
        })

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`state_dict`; later updates match the saved agent's bit for bit."""
        if state.get("algo", self.algo) != self.algo:
            raise ValueError(f"checkpoint is for {state['algo']!r}, this agent is {self.algo!r}")
        if state.get("network", "paper") != to_dict(self.cfg.network):
            raise ValueError(f"checkpoint is for the network {state.get('network', 'paper')!r}, this agent has "
                             f"{to_dict(self.cfg.network)!r}")
        self.actor.load_state_dict(state["actor"])
        self.critics.load_state_dict(state["critic"])
        self.actor_target.load_state_dict(state["actor_target"])
        self.critics_target.load_state_dict(state["critic_target"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.updates = int(state["updates"])
        self.noise_rng.set_state(state["noise_rng"].cpu())


class AutogradDDPG(AutogradTD3):
    """DDPG (Lillicrap et al. 2016): one critic, no target smoothing, actor and targets every update."""

    n_critics, smoothing, delayed, algo = 1, False, False, "ddpg"
