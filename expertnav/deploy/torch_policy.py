"""A policy checkpoint run with PyTorch, with the interface of :class:`expertnav.deploy.runtime.Policy`.

``TorchPolicy(path)`` loads a ``.pt`` checkpoint or a run folder (``RUN_DIR/checkpoints/latest.pt``,
see :mod:`expertnav.core.checkpoint`) and runs its actor; the observation is built by the runtime,
exactly as for an ONNX file. It needs torch (the ``train`` extra): on a robot, export the run with
``expertnav export RUN --onnx policy.onnx`` and use :class:`~expertnav.deploy.runtime.Policy`, which
needs numpy and onnxruntime only. This is the one deploy module that imports torch to run a policy.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from expertnav.core import constants as C
from expertnav.core.checkpoint import load_actor
from expertnav.deploy.runtime import Policy


class TorchPolicy(Policy):
    """A deterministic policy from a checkpoint (PyTorch). ``backend`` is ``"torch"``; ``meta`` is
    the checkpoint's meta (config, coefficients...). ``act``, ``observation``, ``command`` and the
    rest are :class:`~expertnav.deploy.runtime.Policy`'s."""

    backend = "torch"

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self.actor, self.meta = load_actor(self.path)

    def _forward(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        with torch.inference_mode():
            at = self.actor(torch.from_numpy(x))
            return at.numpy(), C.action_to_command(at).numpy()
