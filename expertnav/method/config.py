"""The configuration of a run of the paper's method: the core's sections plus the reward
(section 3.3) and the expert buffer E (section 4.2), in the YAML layout of ``expertnav/configs/``."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Optional

from expertnav.core.config import AgentConfig, EnvConfig, ReplayConfig, TrainConfig, _require
from expertnav.core.config import load_config as _load_config
from expertnav.method.rewards import REGISTRY


@dataclasses.dataclass
class RewardConfig:
    """The immediate reward (section 3.3, eqs 10-14, 18, 20-22)."""

    name: str = "expert"
    """Registry name: 'expert', 'expert_nonlinear', 'hc', 'hc_obs', 'r1', 'r2' (see expertnav.method.rewards)."""
    coefficients: Optional[str] = None
    """coefficients.yaml written by `expertnav fit`; None uses the paper's Table 3 values."""
    model: Optional[str] = None
    """nonlinear.yaml written by `expertnav fit --model nonlinear`: the expected command of 'expert_nonlinear'
    (required by it, unused by the other rewards)."""
    fit: str = "ratio_mean"
    """Which fit of the coefficients file to use: 'ratio_mean' (eqs 6-9) or 'least_squares'."""
    r_goal: float = 100.0
    """r_g of eq 18."""
    r_collision: float = -100.0
    """r_c of eq 18."""
    shift: float = 0.0
    """Not in the paper: added to every non-terminal immediate reward (before eq 18's r_g and r_c).
    -1 makes the expert-feature reward of eqs 10-14 never positive (0 only for the expert's own
    command), so standing still costs about -1 a step instead of paying about +0.05
    (docs/results.md, "Why the policy stands still"). 0: the paper's reward."""

    def validate(self) -> None:
        if self.name not in REGISTRY:
            raise ValueError(f"name must be one of {sorted(REGISTRY)}, got {self.name!r}")
        if self.fit not in ("ratio_mean", "least_squares"):
            raise ValueError(f"fit must be 'ratio_mean' or 'least_squares', got {self.fit!r}")
        if self.name == "expert_nonlinear" and not self.model:
            raise ValueError("model must name the file of `expertnav fit DIR --model nonlinear` for reward "
                             "'expert_nonlinear'")


@dataclasses.dataclass
class BufferConfig(ReplayConfig):
    """The experience buffer H and the expert buffer E (section 4.2); n_step applies to both."""

    e_batch: int = 2
    """Samples drawn from E per update; 0 is 'w/o buffer' (then h_batch is the whole batch)."""
    demos: Optional[str] = None
    """Folder of demonstration JSON files that fills E (required when e_batch > 0)."""
    e_batch_start: Optional[int] = None
    """Not in the paper: samples from E in the first update, falling linearly to ``e_batch`` over
    ``e_anneal_steps`` updates while the batch stays ``h_batch + e_batch`` (H takes the rest;
    expertnav.core.replay.MixedSampler). None: every batch takes ``e_batch`` from E."""
    e_anneal_steps: int = 0
    """Updates over which E's share anneals from ``e_batch_start`` to ``e_batch``."""

    def validate(self) -> None:
        _require(self.e_batch >= 0, "e_batch", ">= 0", self.e_batch)
        _require(self.e_anneal_steps >= 0, "e_anneal_steps", ">= 0", self.e_anneal_steps)
        if self.e_batch_start is not None:
            _require(0 <= self.e_batch_start <= self.h_batch + self.e_batch, "e_batch_start",
                     "in [0, h_batch + e_batch]", self.e_batch_start)
        super().validate()

    def extra_batch(self) -> int:
        return self.e_batch


@dataclasses.dataclass
class Config:
    """A whole run of the method: what `expertnav train --config` reads."""

    env: EnvConfig = dataclasses.field(default_factory=EnvConfig)
    reward: RewardConfig = dataclasses.field(default_factory=RewardConfig)
    agent: AgentConfig = dataclasses.field(default_factory=AgentConfig)
    buffer: BufferConfig = dataclasses.field(default_factory=BufferConfig)
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig)


def load_config(path: str | Path | None = None, overrides: dict | None = None) -> Config:
    """:func:`expertnav.core.config.load_config` of a method :class:`Config`."""
    return _load_config(path, overrides, cls=Config)
