"""Learning agents: TD3 / DDPG (section 4) over the networks of Tables 1-2 or any other.

``make_agent(cfg, seed)`` builds the agent of ``AgentConfig.algo`` over ``AgentConfig.network``:
the closed-form agent (:mod:`expertnav.core.agents.td3`) for the paper's networks, the plain
autograd one (:mod:`expertnav.core.agents.autograd`) for any other; ``make_actor(cfg)`` builds the
actor a checkpoint of that network loads into.
"""

from expertnav.core.agents.autograd import AutogradDDPG, AutogradTD3
from expertnav.core.agents.factory import make_actor, make_agent, make_critic
from expertnav.core.agents.mlp import MLPActor, MLPCritic
from expertnav.core.agents.networks import Actor, Critic, CriticEnsemble, TwinCritic
from expertnav.core.agents.td3 import DDPG, TD3, OffPolicyAgent

__all__ = ["Actor", "Critic", "CriticEnsemble", "TwinCritic", "MLPActor", "MLPCritic", "OffPolicyAgent", "TD3",
           "DDPG", "AutogradTD3", "AutogradDDPG", "make_agent", "make_actor", "make_critic"]
