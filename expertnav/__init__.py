"""expertnav: expert-demonstration-feature rewards and TD3 for floor-cleaning robot navigation.

Implements Cimurs & Merchan-Cruz, "Leveraging Expert Demonstration Features for Deep
Reinforcement Learning in Floor Cleaning Robot Navigation", Sensors 2022, 22, 7750, read as
docs/paper.md documents. Importing the package registers the Gymnasium environment
``expertnav/Nav-v0`` by name (:mod:`expertnav.core.registration`): it imports neither Gymnasium
nor the simulator, so ``import expertnav.deploy.runtime`` stays light.
"""

__version__ = "0.1.0"

from expertnav.core.registration import register_on_gymnasium_import as _register  # noqa: E402

_register()
