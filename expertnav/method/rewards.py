"""Immediate rewards, vectorized over a batch, in one registry selected by name.

Every reward has the signature of docs/ARCHITECTURE.md,
``reward(obs, vw, next_obs, goal, collision) -> (B,)``: ``obs`` is the state s_t in which the
executed command ``vw`` = (v_t, w_t) was chosen, ``next_obs`` is s_{t+1}, and the eq 18 terminal
rewards replace the immediate one on goal (r_g) and collision (r_c). The same function rewards
the online transitions and builds the expert buffer E.
"""

from __future__ import annotations

from typing import Callable, Mapping, NamedTuple, Optional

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


class Expected(NamedTuple):
    """The expert's expected command in each state of a batch, each (B,), inside the action range."""

    v_o: np.ndarray
    """v expected from l_min (eq 10's, eq 2 linear), m/s in [0, 1]."""
    abs_w_o: np.ndarray
    """|w| expected from l_min (eq 11's, eq 3 linear), rad/s in [0, 1]."""
    v_phi: np.ndarray
    """v expected from theta (eq 12's, eq 4 linear), m/s in [0, 1]."""
    w_phi: np.ndarray
    """w expected from theta (eq 13's, eq 5 linear), rad/s in [-1, 1]."""


#: ``expected(l_min, theta) -> Expected``: l_min (B,) m, theta (B,) rad
ExpectedFn = Callable[[np.ndarray, np.ndarray], Expected]


def linear_expected(o_v: float, o_w: float, phi_v: float, phi_w: float) -> ExpectedFn:
    """The one-parameter models of eqs 2-5 with the coefficients of eqs 6-9, clipped to the action range."""

    def expected(l_min: np.ndarray, theta: np.ndarray) -> Expected:
        l_safe = np.maximum(l_min, 1e-3)
        return Expected(v_o=np.clip(l_min * o_v, 0.0, 1.0), abs_w_o=np.clip(o_w / l_safe, 0.0, 1.0),
                        v_phi=np.clip(phi_v / np.maximum(np.abs(theta), 1e-3), 0.0, 1.0),
                        w_phi=np.clip(theta * phi_w, -1.0, 1.0))

    return expected


def expert_terms(e: Expected, v: np.ndarray, w: np.ndarray) -> Expected:
    """The four distances of eqs 10-13 between the command (v, w) (B,) and the expected one, each (B,)."""
    return Expected(v_o=np.abs(v - e.v_o),  # eq 10
                    abs_w_o=np.abs(np.abs(w) - e.abs_w_o),  # eq 11 (magnitude)
                    v_phi=np.abs(v - e.v_phi),  # eq 12
                    w_phi=np.abs(w - e.w_phi))  # eq 13


def expert_immediate(expected: ExpectedFn) -> Immediate:
    """Eqs 10-14, normalized to [-1, 1] (docs/paper.md, "Expert-feature reward"), around ``expected``."""

    def r(obs, vw, next_obs):
        l_min, _, theta = _state(obs)
        t = expert_terms(expected(l_min, theta), vw[:, 0], vw[:, 1])
        s = t.v_o + t.abs_w_o + t.v_phi + t.w_phi  # eq 14, the four distinct terms; max 5
        return 1.0 - 2.0 * s / 5.0

    return r


@register("expert")
def expert_reward(o_v: float, o_w: float, phi_v: float, phi_w: float) -> Immediate:
    """Eqs 10-14 around the linear models of eqs 2-9."""
    return expert_immediate(linear_expected(o_v, o_w, phi_v, phi_w))


@register("expert_nonlinear")
def expert_nonlinear_reward(model=None, **_) -> Immediate:
    """Eqs 10-14 around a non-linear model's expected command (the paper's section 7;
    ``model.expected``: an :data:`ExpectedFn`, e.g. :class:`expertnav.method.nonlinear.NonlinearExpert`)."""
    if model is None:
        raise ValueError("reward 'expert_nonlinear' needs a model: reward.model, the file of "
                         "`expertnav fit DIR --model nonlinear`")
    return expert_immediate(model.expected)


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
                r_collision: float = R_COLLISION, model=None, shift: float = 0.0):
    """The full eq 18 reward ``(obs, vw, next_obs, goal, collision) -> (B,)`` for ``name``.

    ``coefficients`` (o_v, o_w, phi_v, phi_w) are used by 'expert'; default: Table 3. ``model`` (with
    ``expected(l_min, theta) -> Expected``) is used by 'expert_nonlinear', which needs one. ``shift``
    is added to the immediate reward of every step that is neither goal nor collision (not in the
    paper; RewardConfig.shift).
    """
    if name not in REGISTRY:
        raise ValueError(f"unknown reward {name!r}; expected one of {sorted(REGISTRY)}")
    coeffs = dict(PAPER_COEFFICIENTS if coefficients is None else coefficients)
    missing = {"o_v", "o_w", "phi_v", "phi_w"} - set(coeffs)
    if name == "expert" and missing:
        raise ValueError(f"expert reward needs coefficients {sorted(missing)}")
    kw = {k: float(coeffs[k]) for k in ("o_v", "o_w", "phi_v", "phi_w") if k in coeffs}
    immediate = REGISTRY[name](model=model) if name == "expert_nonlinear" else REGISTRY[name](**kw)

    def reward(obs, vw, next_obs, goal, collision):
        vw = np.asarray(vw, dtype=np.float64)
        r_t = immediate(obs, vw, next_obs)
        if shift:
            r_t = r_t + shift
        return np.where(goal, r_goal, np.where(collision, r_collision, r_t))  # eq 18

    reward.name = name  # type: ignore[attr-defined]
    return reward


def reward_from_config(cfg) -> Callable:
    """Build the reward of a RewardConfig (coefficients file or Table 3; the model file of 'expert_nonlinear')."""
    coeffs, model = None, None
    if cfg.coefficients:
        from expertnav.method.features import load_coefficients

        coeffs = load_coefficients(cfg.coefficients, fit=cfg.fit)
    if cfg.name == "expert_nonlinear":
        from expertnav.method.nonlinear import load_model

        if not cfg.model:
            raise ValueError("reward.model: reward 'expert_nonlinear' needs the model file of "
                             "`expertnav fit DIR --model nonlinear`")
        model = load_model(cfg.model)
    return make_reward(cfg.name, coeffs, cfg.r_goal, cfg.r_collision, model=model, shift=cfg.shift)
