"""Networks and agents from an :class:`~expertnav.core.config.AgentConfig`.

``agent.network`` picks the networks and with them the agent: 'paper' (Tables 1-2) gets the
closed-form agent of :mod:`expertnav.core.agents.td3` (:class:`TD3`, :class:`DDPG`), any other
network the plain autograd agent of :mod:`expertnav.core.agents.autograd` (:class:`AutogradTD3`,
:class:`AutogradDDPG`). Both take the same batches, return the same stats and checkpoint the same way.
"""

from __future__ import annotations

from typing import Union

import torch
from torch import nn

from expertnav.core.agents.autograd import AutogradDDPG, AutogradTD3
from expertnav.core.agents.mlp import MLPActor, MLPCritic
from expertnav.core.agents.networks import Actor, Critic
from expertnav.core.agents.td3 import DDPG, TD3
from expertnav.core.config import AgentConfig

ALGOS = ("td3", "ddpg")
Agent = Union[TD3, DDPG, AutogradTD3, AutogradDDPG]


def make_actor(cfg: AgentConfig) -> nn.Module:
    """A freshly initialised actor of ``cfg.network`` (obs (B, 24) -> a (B, 2)); its
    ``state_dict`` takes the weights of a checkpoint of that network."""
    if cfg.network == "paper":
        return Actor(cfg.scale_inputs)
    return MLPActor(cfg.network.hidden, cfg.network.layer_norm, cfg.scale_inputs)


def make_critic(cfg: AgentConfig) -> nn.Module:
    """A freshly initialised critic of ``cfg.network`` ((obs (B, 24), a (B, 2)) -> Q (B, 1))."""
    if cfg.network == "paper":
        return Critic(cfg.scale_inputs)
    return MLPCritic(cfg.network.hidden, cfg.network.layer_norm, cfg.scale_inputs)


def make_agent(cfg: AgentConfig, seed: int = 0) -> Agent:
    """The agent of ``cfg.algo`` ('td3' or 'ddpg') over ``cfg.network``, initialised from ``seed``:
    closed-form for the paper's networks, plain autograd for any other and for the paper's with a
    key the closed form lacks (:meth:`AgentConfig.autograd_only`: ``bc_alpha``, no target networks)."""
    if cfg.algo not in ALGOS:
        raise ValueError(f"unknown agent algo {cfg.algo!r}; expected one of {sorted(ALGOS)}")
    if cfg.network == "paper" and not cfg.autograd_only():
        return (TD3 if cfg.algo == "td3" else DDPG)(cfg, seed)
    cls = AutogradTD3 if cfg.algo == "td3" else AutogradDDPG
    with torch.random.fork_rng(devices=[]):  # the seed fixes the initial weights, on every device
        torch.manual_seed(int(seed))
        actor, critics = make_actor(cfg), [make_critic(cfg) for _ in range(cls.n_critics)]
    return cls(actor, critics, cfg, seed)
