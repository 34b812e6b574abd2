"""Following a given path on the robot: the waypoint handed to the policy (numpy only).

A robot's global planner (Nav2's ``planner_server`` on ``/plan``, move_base's on
``/move_base/NavfnROS/plan``) hands the node a path in the odometry frame; :class:`PathFollower`
turns the robot's pose into the goal of the observation (eq 15's delta and theta are then built
from it exactly as from any goal, :func:`expertnav.deploy.runtime.goal_vector`). The rule is the
simulated routes' (:class:`expertnav.core.routing.RouteFollower`, the shared part in
:mod:`expertnav.core.paths`):

- **progress** ``s``: m along the path to the point closest to the robot, searched only from the
  progress made so far to ``window`` m beyond it (never back, nor ahead to a later stretch that
  passes near);
- **the waypoint**: the point ``lookahead`` m along the path beyond that, never past the path's
  last point;
- **done**: the robot is within eta_delta = 0.3 m of the last point (the goal check of the
  simulator and of a plain goal), having made its way along the path to within 1 m of its end
  (so that a loop, which ends where it starts, is driven first).

Without a map there is no replanning and no line-of-sight check: the planner that sent the path
sends the next one (a new path resets the progress).
"""

from __future__ import annotations

import math

import numpy as np

from expertnav.core import constants as C
from expertnav.core.paths import DEFAULT_WINDOW, arc_lengths, as_path, point_at, progress_in_window

#: m; of 1.0-2.5 m, 1.0 m got the trained policy to the most goals on long routes (docs/routes.md)
DEFAULT_LOOKAHEAD = 1.0
DONE_PROGRESS = 1.0  #: m: the progress must be within this of the path's end for the goal to count


class PathFollower:
    """One robot's progress along ``path`` ((K, 2) [x, y] points, m, in the odometry frame; K >= 1)
    and its waypoint (module docstring). ``lookahead``, ``window``: m. ValueError for a path that
    is not (K, 2) finite numbers, or a negative or non-finite distance."""

    def __init__(self, path, lookahead: float = DEFAULT_LOOKAHEAD, window: float = DEFAULT_WINDOW) -> None:
        for name, v in (("lookahead", lookahead), ("window", window)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: expected a distance >= 0 m, got {v!r}")
        self.path = as_path(path).copy()
        self.path.flags.writeable = False
        self.lookahead, self.window = float(lookahead), float(window)
        self._cum = arc_lengths(self.path)
        self.s = 0.0
        self.distance = math.nan  # m from the path at the last update

    @property
    def length(self) -> float:
        """m: the path's length."""
        return float(self._cum[-1])

    @property
    def end(self) -> np.ndarray:
        """The path's last point (2,): the final goal."""
        return self.path[-1]

    def update(self, pose) -> np.ndarray:
        """Progress for ``pose`` ([x, y] or [x, y, yaw]) and the waypoint (2,) to hand the policy."""
        near = progress_in_window(self.path, self._cum, self.s, pose, self.window)
        self.s, self.distance = near.s, near.distance
        return point_at(self.path, self.s + self.lookahead)

    def done(self, pose) -> bool:
        """Whether ``pose`` is within eta_delta (0.3 m) of the path's end, with the progress within
        1 m of it (updates the progress)."""
        self.update(pose)
        p = np.asarray(pose, dtype=np.float64).ravel()
        return (math.hypot(p[0] - self.end[0], p[1] - self.end[1]) < C.ETA_DELTA
                and self.s >= self.length - DONE_PROGRESS)

    def remaining(self) -> float:
        """m of path beyond the progress made."""
        return max(0.0, self.length - self.s)
