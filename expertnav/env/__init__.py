"""Gymnasium environments over the batched simulator: ``expertnav/Nav-v0`` (Env and VectorEnv)."""

from expertnav.env.nav_env import NavEnv, sparse_reward
from expertnav.env.vector import NavVectorEnv

ENV_ID = "expertnav/Nav-v0"


def register_envs() -> None:
    """Register ``expertnav/Nav-v0`` (single env and native vector entry point)."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="expertnav.env.nav_env:NavEnv",
                           vector_entry_point="expertnav.env.vector:NavVectorEnv")


__all__ = ["ENV_ID", "NavEnv", "NavVectorEnv", "register_envs", "sparse_reward"]
