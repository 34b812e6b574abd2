"""Gymnasium environments over the batched simulator: ``expertnav/Nav-v0`` (Env and VectorEnv).

The registration declares ``max_episode_steps=500``, the simulator's own truncation
(``SimConfig.max_steps``), so ``env.spec.max_episode_steps`` is right and wrappers that read it
(TimeAwareObservation) work. ``gymnasium.make`` puts its TimeLimit wrapper at that length (or at
the ``max_episode_steps`` given to it); ``gymnasium.make_vec(..., vectorization_mode=
"vector_entry_point")`` passes ``max_episode_steps`` (500 unless given) to :class:`NavVectorEnv`,
which makes it the simulator's ``max_steps``.
"""

from expertnav.core.env.nav_env import NavEnv, sparse_reward
from expertnav.core.env.vector import NavVectorEnv
from expertnav.core.registration import ENV_ID, MAX_EPISODE_STEPS, register


def register_envs() -> None:
    """Register ``expertnav/Nav-v0`` (single env and native vector entry point); ``import expertnav``
    does it already where Gymnasium is installed (:mod:`expertnav.core.registration`)."""
    import gymnasium

    register(gymnasium)

__all__ = ["ENV_ID", "MAX_EPISODE_STEPS", "NavEnv", "NavVectorEnv", "register_envs", "sparse_reward"]
