"""Learning agents: the networks of Tables 1-2 and TD3 / DDPG (section 4).

``make_agent(cfg, seed)`` builds the agent named by ``AgentConfig.algo``.
"""

from expertnav.core.agents.networks import Actor, Critic, CriticEnsemble, TwinCritic
from expertnav.core.agents.td3 import DDPG, TD3, OffPolicyAgent, make_agent

__all__ = ["Actor", "Critic", "CriticEnsemble", "TwinCritic", "OffPolicyAgent", "TD3", "DDPG", "make_agent"]
