"""Hand-written controllers used as baselines: a go-to-goal driver with no obstacle avoidance."""

from __future__ import annotations

import numpy as np


def go_to_goal(obs: np.ndarray, k_w: float = 1.5, v_max: float = 0.8) -> np.ndarray:
    """'Turn toward the goal and drive': obs (N, 24) -> actor-space actions (N, 2).

    w = clip(k_w theta, -1, 1); v = v_max * max(0, 1 - 2 |theta| / pi) (slow while turning).
    It never looks at the lidar.
    """
    theta = obs[:, 21].astype(np.float64)
    w = np.clip(k_w * theta, -1.0, 1.0)
    v = v_max * np.clip(1.0 - 2.0 * np.abs(theta) / np.pi, 0.0, 1.0)
    return np.stack([2.0 * v - 1.0, w], axis=1)
