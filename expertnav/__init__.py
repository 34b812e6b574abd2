"""expertnav: expert-demonstration-feature rewards and TD3 for floor-cleaning robot navigation.

Implements Cimurs & Merchan-Cruz, "Leveraging Expert Demonstration Features for Deep
Reinforcement Learning in Floor Cleaning Robot Navigation", Sensors 2022, 22, 7750, read as
docs/paper.md documents. Importing the package registers the Gymnasium environment
``expertnav/Nav-v0``.
"""

__version__ = "0.1.0"

from expertnav.core.env import register_envs as _register_envs  # noqa: E402

_register_envs()
