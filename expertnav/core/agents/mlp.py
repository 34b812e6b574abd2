"""MLP actor and critic (``agent.network: {type: mlp, ...}``, :class:`~expertnav.core.config.MLPNetworkConfig`).

The same interface as the networks of Tables 1-2 (:mod:`expertnav.core.agents.networks`): the
actor maps the observation of eq 15 ``(B, 24)`` to an action ``(B, 2)`` in ``(-1, 1)`` (tanh), the
critic maps ``(obs (B, 24), a (B, 2))`` to ``Q (B, 1)``, and both scale the observation inside the
network (:class:`~expertnav.core.agents.networks.ObservationScale`), so an exported actor carries
its scaling. Every hidden layer is ``Linear``, then ``LayerNorm`` if asked for, then ``ReLU``.
They are trained by the plain autograd agent (:mod:`expertnav.core.agents.autograd`).
"""

from __future__ import annotations

from typing import Sequence

import torch
from torch import Tensor, nn

from expertnav.core.agents.networks import ObservationScale
from expertnav.core.constants import ACT_DIM, OBS_DIM


def mlp(inputs: int, hidden: Sequence[int], outputs: int, layer_norm: bool = False) -> nn.Sequential:
    """``inputs -> hidden[0] -> ... -> hidden[-1] -> outputs``: each hidden layer Linear,
    (LayerNorm), ReLU; the last layer a plain Linear."""
    layers: list[nn.Module] = []
    for width in hidden:
        layers.append(nn.Linear(inputs, width))
        if layer_norm:
            layers.append(nn.LayerNorm(width))
        layers.append(nn.ReLU())
        inputs = width
    layers.append(nn.Linear(inputs, outputs))
    return nn.Sequential(*layers)


class MLPActor(nn.Module):
    """Actor ``A(s) = tanh(MLP(scale * s))``: observation ``(B, 24)`` -> action ``(B, 2)``."""

    def __init__(self, hidden: Sequence[int] = (256, 256), layer_norm: bool = False,
                 scale_inputs: bool = True) -> None:
        super().__init__()
        self.scale = ObservationScale(scale_inputs)
        self.net = mlp(OBS_DIM, hidden, ACT_DIM, layer_norm)

    def forward(self, obs: Tensor) -> Tensor:
        return torch.tanh(self.net(self.scale(obs)))


class MLPCritic(nn.Module):
    """Critic ``C(s, a) = MLP(concat(scale * s, a))``: ``(obs (B, 24), a (B, 2)) -> Q (B, 1)``."""

    def __init__(self, hidden: Sequence[int] = (256, 256), layer_norm: bool = False,
                 scale_inputs: bool = True) -> None:
        super().__init__()
        self.scale = ObservationScale(scale_inputs)
        self.net = mlp(OBS_DIM + ACT_DIM, hidden, 1, layer_norm)

    def forward(self, obs: Tensor, act: Tensor) -> Tensor:
        return self.net(torch.cat([self.scale(obs), act], dim=-1))
