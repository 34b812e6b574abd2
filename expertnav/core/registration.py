"""Register ``expertnav/Nav-v0`` with Gymnasium by name, importing neither the env nor the simulator.

``import expertnav`` calls :func:`register_on_gymnasium_import`: the entry points are strings
(``"expertnav.core.env.nav_env:NavEnv"``), so Gymnasium imports the env (and with it the simulator
and numba) only when ``gymnasium.make`` builds one. Gymnasium itself is not imported either: if it
is imported already the env is registered at once; if it is installed but not imported, the
registration runs right after its first import (a one-shot import hook); if it is not installed,
nothing happens. So the robot runtime (:mod:`expertnav.deploy.runtime`), which imports ``expertnav``,
loads neither Gymnasium nor the simulator.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
from typing import Any

from expertnav.core.constants import MAX_EPISODE_STEPS as _MAX_EPISODE_STEPS

ENV_ID = "expertnav/Nav-v0"
#: the registered max_episode_steps (500), the simulator's own truncation (``SimConfig.max_steps``)
MAX_EPISODE_STEPS = _MAX_EPISODE_STEPS
ENTRY_POINT = "expertnav.core.env.nav_env:NavEnv"
VECTOR_ENTRY_POINT = "expertnav.core.env.vector:NavVectorEnv"


def register(gymnasium: Any) -> None:
    """Register ``expertnav/Nav-v0`` (single env and native vector entry point) in ``gymnasium``
    (the imported module; this module never imports it). Does nothing if it is registered already."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT,
                           max_episode_steps=MAX_EPISODE_STEPS)


class _RegisterAfterImport(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds ``gymnasium`` with the other finders, runs its module, then registers the env; then
    gets out of the way (removed from ``sys.meta_path``, the module's own loader put back)."""

    def find_spec(self, name, path=None, target=None):
        if name != "gymnasium":
            return None
        self._remove()
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None:
            return spec
        self._loader = spec.loader
        spec.loader = self
        return spec

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module) -> None:
        spec = module.__spec__
        spec.loader = module.__loader__ = self._loader
        self._loader.exec_module(module)
        register(module)

    def _remove(self) -> None:
        if self in sys.meta_path:
            sys.meta_path.remove(self)


def register_on_gymnasium_import() -> None:
    """Register the env now if Gymnasium is imported, after its import if it is only installed,
    never if it is missing (see the module doc)."""
    gym = sys.modules.get("gymnasium")
    if gym is not None:
        register(gym)
        return
    if any(isinstance(f, _RegisterAfterImport) for f in sys.meta_path):
        return
    try:
        installed = importlib.util.find_spec("gymnasium") is not None
    except (ImportError, ValueError):
        installed = False
    if installed:
        sys.meta_path.insert(0, _RegisterAfterImport())
