"""Hand-written controllers used as baselines: a go-to-goal driver with no obstacle avoidance, and pure
pursuit path tracking (Coulter 1992) for following a global plan."""

from __future__ import annotations

import math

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


ROTATE_ABOVE = math.pi / 3  #: rad: a goal point further off the heading is turned to on the spot first


def rotate_to_heading(vw: np.ndarray, bearing: np.ndarray, above: float = ROTATE_ABOVE,
                      w_max: float = 1.0) -> np.ndarray:
    """Commands (v, w) (N, 2), with those whose goal point's ``bearing`` (N,) rad off the heading
    exceeds ``above`` replaced by a turn on the spot toward it at ``w_max`` (Nav2's regulated pure
    pursuit's rotate-to-heading): driving to it on a wide arc, or a policy standing still at it, is
    what that avoids. A new array."""
    out = np.array(vw, dtype=np.float64, copy=True)
    spin = np.abs(bearing) > above
    out[spin, 0] = 0.0
    out[spin, 1] = np.where(bearing[spin] >= 0, w_max, -w_max)
    return out


def pure_pursuit(pose: np.ndarray, target: np.ndarray, v: float = 0.5, w_max: float = 1.0,
                 spin_above: float = ROTATE_ABOVE) -> np.ndarray:
    """Pure pursuit path tracking (R. C. Coulter, *Implementation of the Pure Pursuit Path Tracking
    Algorithm*, CMU-RI-TR-92-01, 1992): poses (N, 3) and their goal points on the path (N, 2),
    e.g. a :class:`~expertnav.core.routing.RouteFollower`'s waypoint at a lookahead of about 1 m
    -> commands (v, w) (N, 2) in m/s, rad/s (not actor space).

    The arc through the robot, tangent to its heading, that meets the goal point has curvature
    gamma = 2 y / l^2 (y: the point's lateral offset in the robot frame, l: its distance); the
    robot drives it at ``v``, slowed to w_max / |gamma| where the turn rate would exceed
    ``w_max``. A goal point more than ``spin_above`` rad off the heading (behind it, or at a start
    facing away from the path) is turned to on the spot first, as the rotate-to-heading of
    Nav2's regulated pure pursuit does, rather than driven to on a wide arc. It never looks at the lidar.
    """
    pose = np.asarray(pose, dtype=np.float64).reshape(-1, 3)
    d = np.asarray(target, dtype=np.float64).reshape(-1, 2) - pose[:, :2]
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    x, y = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
    l2 = np.maximum(x * x + y * y, 1e-12)
    gamma = 2.0 * y / l2
    speed = np.minimum(v, w_max / np.maximum(np.abs(gamma), 1e-12))
    w = np.clip(speed * gamma, -w_max, w_max)
    return rotate_to_heading(np.stack([speed, w], axis=1), np.arctan2(y, x), spin_above, w_max)
