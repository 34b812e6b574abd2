"""Immediate rewards, vectorized over a batch, in one registry selected by name.

Every reward has the signature of docs/ARCHITECTURE.md,
``reward(obs, vw, next_obs, goal, collision) -> (B,)``: ``obs`` is the state s_t in which the
executed command ``vw`` = (v_t, w_t) was chosen, ``next_obs`` is s_{t+1}, and the eq 18 terminal
rewards replace the immediate one on goal (r_g) and collision (r_c). The same function rewards
the online transitions and builds the expert buffer E.
"""

from __future__ import annotations

from typing import Callable, Mapping, Optional

import numpy as np

from expertnav.core.constants import PAPER_COEFFICIENTS, R_COLLISION, R_GOAL

Immediate = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
REGISTRY: dict[str, Callable[..., Immediate]] = {}
CANDIDATES = ("r1", "r2")  #: refs [38], [39] reconstructed as candidates (docs/paper.md, "Baseline rewards")


def register(name: str):
    def deco(factory):
        REGISTRY[name] = factory
        return factory

    return deco


def _state(obs: np.ndarray):
    """l_min (B,) m, delta (B,) m, theta (B,) rad of observations (B, 24)."""
    obs = np.asarray(obs, dtype=np.float64)
    return obs[:, :20].min(axis=1), obs[:, 20], obs[:, 21]


@register("expert")
def expert_reward(o_v: float, o_w: float, phi_v: float, phi_w: float) -> Immediate:
    """Eqs 10-14, normalized to [-1, 1] (docs/paper.md, "Expert-feature reward")."""

    def r(obs, vw, next_obs):
        l_min, _, theta = _state(obs)
        v, w = vw[:, 0], vw[:, 1]
        l_safe = np.maximum(l_min, 1e-3)
        r_v_o = np.abs(v - np.clip(l_min * o_v, 0.0, 1.0))  # eq 10
        r_w_o = np.abs(np.abs(w) - np.clip(o_w / l_safe, 0.0, 1.0))  # eq 11 (magnitude)
        r_v_phi = np.abs(v - np.clip(phi_v / np.maximum(np.abs(theta), 1e-3), 0.0, 1.0))  # eq 12
        r_w_phi = np.abs(w - np.clip(theta * phi_w, -1.0, 1.0))  # eq 13
        s = r_v_o + r_w_o + r_v_phi + r_w_phi  # eq 14, the four distinct terms; max 5
        return 1.0 - 2.0 * s / 5.0

    return r


@register("hc")
def hc_reward(**_) -> Immediate:
    """H.C. w/o obs, eq 20: v - |w|."""
    return lambda obs, vw, next_obs: vw[:, 0] - np.abs(vw[:, 1])


@register("hc_obs")
def hc_obs_reward(**_) -> Immediate:
    """H.C. w/ obs, eqs 21-22: v - |w| - r_obs, r_obs = 1 - l_min if l_min < 1 else 0."""

    def r(obs, vw, next_obs):
        l_min = _state(obs)[0]
        r_obs = np.where(l_min < 1.0, 1.0 - l_min, 0.0)
        return vw[:, 0] - np.abs(vw[:, 1]) - r_obs

    return r


@register("r1")
def r1_reward(**_) -> Immediate:
    """Candidate for ref [38] (docs/paper.md, "Baseline rewards"): heading alignment, 1 - 2 sqrt(|theta| / pi)."""
    return lambda obs, vw, next_obs: 1.0 - 2.0 * np.sqrt(np.abs(_state(obs)[2]) / np.pi)


@register("r2")
def r2_reward(**_) -> Immediate:
    """Candidate for ref [39] (docs/paper.md, "Baseline rewards"): progress to the goal, 30 (delta_t - delta_{t+1})."""
    return lambda obs, vw, next_obs: 30.0 * (_state(obs)[1] - _state(next_obs)[1])


def make_reward(name: str, coefficients: Optional[Mapping[str, float]] = None, r_goal: float = R_GOAL,
                r_collision: float = R_COLLISION):
    """The full eq 18 reward ``(obs, vw, next_obs, goal, collision) -> (B,)`` for ``name``.

    ``coefficients`` (o_v, o_w, phi_v, phi_w) are used by 'expert'; default: Table 3.
    """
    if name not in REGISTRY:
        raise ValueError(f"unknown reward {name!r}; expected one of {sorted(REGISTRY)}")
    coeffs = dict(PAPER_COEFFICIENTS if coefficients is None else coefficients)
    missing = {"o_v", "o_w", "phi_v", "phi_w"} - set(coeffs)
    if name == "expert" and missing:
        raise ValueError(f"expert reward needs coefficients {sorted(missing)}")
    immediate = REGISTRY[name](**{k: float(coeffs[k]) for k in ("o_v", "o_w", "phi_v", "phi_w") if k in coeffs})

    def reward(obs, vw, next_obs, goal, collision):
        vw = np.asarray(vw, dtype=np.float64)
        r_t = immediate(obs, vw, next_obs)
        return np.where(goal, r_goal, np.where(collision, r_collision, r_t))  # eq 18

    reward.name = name  # type: ignore[attr-defined]
    return reward


def reward_from_config(cfg) -> Callable:
    """Build the reward of a RewardConfig (coefficients file or Table 3)."""
    coeffs = None
    if cfg.coefficients:
        from expertnav.method.features import load_coefficients

        coeffs = load_coefficients(cfg.coefficients, fit=cfg.fit)
    return make_reward(cfg.name, coeffs, cfg.r_goal, cfg.r_collision)
