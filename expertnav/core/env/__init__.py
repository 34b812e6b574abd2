"""Gymnasium environments over the batched simulator: ``expertnav/Nav-v0`` (Env and VectorEnv).

The registration declares ``max_episode_steps=500``, the simulator's own truncation
(``SimConfig.max_steps``), so ``env.spec.max_episode_steps`` is right and wrappers that read it
(TimeAwareObservation) work. ``gymnasium.make`` puts its TimeLimit wrapper at that length (or at
the ``max_episode_steps`` given to it); ``gymnasium.make_vec(..., vectorization_mode=
"vector_entry_point")`` passes ``max_episode_steps`` (500 unless given) to :class:`NavVectorEnv`,
which makes it the simulator's ``max_steps``.
"""

from expertnav.core.config import SimConfig
from expertnav.core.env.nav_env import NavEnv, sparse_reward
from expertnav.core.env.vector import NavVectorEnv

ENV_ID = "expertnav/Nav-v0"
MAX_EPISODE_STEPS = SimConfig().max_steps  #: the registered max_episode_steps (500)


def register_envs() -> None:
    """Register ``expertnav/Nav-v0`` (single env and native vector entry point)."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="expertnav.core.env.nav_env:NavEnv",
                           vector_entry_point="expertnav.core.env.vector:NavVectorEnv",
                           max_episode_steps=MAX_EPISODE_STEPS)


__all__ = ["ENV_ID", "MAX_EPISODE_STEPS", "NavEnv", "NavVectorEnv", "register_envs", "sparse_reward"]
