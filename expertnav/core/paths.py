"""Paths as point sequences and the rule that turns one into the policy's goal (numpy only).

A path is a ``(K, 2)`` array of [x, y] points (m), K >= 1, joined by straight segments. This
module is shared by the global planner and route following in core
(:mod:`expertnav.core.planning`, :mod:`expertnav.core.routing`) and by the robot runtime
(:mod:`expertnav.deploy.pathfollow`), which may import numpy only: it needs no grid, no planner.

**The waypoint** (:func:`lookahead_point`, :func:`progress_in_window`): the goal handed to the
policy is the point ``lookahead`` m along the path beyond the path point closest to the robot,
never past the path's end. A follower keeps its progress ``s`` (m along the path) and searches the
closest point only in ``[s, s + window]``, so that it never jumps back, nor ahead to a later
stretch of the path that passes near (behind a wall, or a path that comes back on itself).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

DEFAULT_SPACING = 0.25  #: m between the waypoints of a planned path
DEFAULT_LOOKAHEAD = 2.5  #: m along the path from the robot's closest point to the policy's goal
DEFAULT_STRAY = 1.0  #: m from the path beyond which the robot has strayed
DEFAULT_WINDOW = 3.0  #: m beyond the progress made in which a follower searches the closest path point


def as_xy(p, what: str) -> tuple[float, float]:
    """``p`` ([x, y] or a pose [x, y, yaw]) as two finite floats; ValueError naming ``what``."""
    a = np.asarray(p, dtype=np.float64).ravel()
    if a.size < 2 or not np.isfinite(a[:2]).all():
        raise ValueError(f"{what}: expected finite [x, y] (or [x, y, yaw]), got {p!r}")
    return float(a[0]), float(a[1])


def as_path(path) -> np.ndarray:
    """``path`` as a float64 ``(K, 2)`` array, K >= 1, finite; ValueError otherwise."""
    p = np.asarray(path, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 1 or not np.isfinite(p).all():
        raise ValueError(f"expected a path of finite [x, y] points (K, 2), got shape {p.shape}")
    return p


def arc_lengths(path) -> np.ndarray:
    """(K,) distance along the path to each of its points, m (0 first)."""
    p = as_path(path)
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])


def point_at(path, s: float) -> np.ndarray:
    """The point (2,) ``s`` m along the path, clipped to its ends."""
    p = as_path(path)
    cum = arc_lengths(p)
    s = min(max(float(s), 0.0), float(cum[-1]))
    return np.array([np.interp(s, cum, p[:, 0]), np.interp(s, cum, p[:, 1])])


def resample_path(path, spacing: float = DEFAULT_SPACING) -> np.ndarray:
    """The path through points evenly spaced along it, at most ``spacing`` m apart, its first and
    last points kept."""
    p = as_path(path)
    cum = arc_lengths(p)
    if cum[-1] == 0.0:
        return p[:1].copy()
    s = np.linspace(0.0, cum[-1], max(1, math.ceil(cum[-1] / spacing - 1e-9)) + 1)
    return np.stack([np.interp(s, cum, p[:, 0]), np.interp(s, cum, p[:, 1])], axis=1)


@dataclasses.dataclass(frozen=True)
class PathPoint:
    """The path point closest to the robot: ``s`` m along the path, ``point`` (2,), ``distance`` m away."""

    s: float
    point: np.ndarray
    distance: float


def closest_point(path, pose, s_min: float = 0.0) -> PathPoint:
    """The path point closest to ``pose`` ([x, y] or [x, y, yaw]) among those at least ``s_min`` m
    along it (pass the last ``s`` to keep a robot from jumping back where a path comes back on itself)."""
    p = as_path(path)
    x, y = as_xy(pose, "pose")
    cum = arc_lengths(p)
    if p.shape[0] == 1:
        return PathPoint(0.0, p[0].copy(), float(math.hypot(x - p[0, 0], y - p[0, 1])))
    a, d = p[:-1], np.diff(p, axis=0)
    ll = (d * d).sum(axis=1)
    t = np.clip(((x - a[:, 0]) * d[:, 0] + (y - a[:, 1]) * d[:, 1]) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    s = cum[:-1] + t * np.sqrt(ll)
    lo = min(max(float(s_min), 0.0), float(cum[-1]))
    s = np.maximum(s, lo)  # a segment ending before s_min offers only its part from s_min on
    q = np.stack([np.interp(s, cum, p[:, 0]), np.interp(s, cum, p[:, 1])], axis=1)
    dist = np.hypot(q[:, 0] - x, q[:, 1] - y)
    k = int(np.argmin(dist))
    return PathPoint(float(s[k]), q[k], float(dist[k]))


def progress_in_window(path, cum: np.ndarray, s: float, pose, window: float = DEFAULT_WINDOW) -> PathPoint:
    """The path point closest to ``pose`` among those ``s`` to ``s + window`` m along the path
    (``cum``: its :func:`arc_lengths`); its ``s`` is the follower's new progress (never below ``s``)."""
    i0 = max(0, int(np.searchsorted(cum, s, side="right")) - 1)
    i1 = min(len(cum) - 1, int(np.searchsorted(cum, s + window, side="left")))
    near = closest_point(path[i0:i1 + 1], pose, s_min=s - cum[i0])
    return PathPoint(float(cum[i0] + near.s), near.point, near.distance)


def lookahead_point(path, pose, lookahead: float = DEFAULT_LOOKAHEAD, s_min: float = 0.0) -> np.ndarray:
    """The goal (2,) to hand the policy: ``lookahead`` m along the path beyond the point closest to
    the robot, never past the path's end (its last point, the final goal)."""
    if not (math.isfinite(lookahead) and lookahead >= 0):
        raise ValueError(f"lookahead: expected a distance >= 0, got {lookahead!r}")
    near = closest_point(path, pose, s_min)
    return point_at(path, near.s + lookahead)


def strayed(path, pose, threshold: float = DEFAULT_STRAY, s_min: float = 0.0) -> bool:
    """Whether the robot is more than ``threshold`` m from the path: time to plan again."""
    return closest_point(path, pose, s_min).distance > threshold
