"""The robot runtime's path follower on known small paths: the waypoint rule of the simulated
routes (core.routing.RouteFollower), progress that never jumps back, and the end of the path."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest

from expertnav.core.paths import lookahead_point
from expertnav.deploy.pathfollow import PathFollower

L_PATH = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]])  # 4 m east, then 4 m north


def test_waypoint_is_lookahead_along_the_path_and_never_past_its_end():
    f = PathFollower(L_PATH, lookahead=1.0)
    assert np.allclose(f.update([0.5, 0.2, 0.0]), [1.5, 0.0])
    assert np.allclose(f.update([3.5, -0.1, 0.0]), [4.0, 0.5])  # round the corner: 0.5 m + 0.5 m
    assert np.allclose(f.update([4.1, 3.6, 1.6]), [4.0, 4.0])  # the end, not beyond
    assert f.s == pytest.approx(7.6) and f.remaining() == pytest.approx(0.4)


def test_the_same_waypoint_as_the_core_rule_on_a_path_without_loops():
    rng = np.random.default_rng(0)
    path = np.cumsum(rng.uniform(-1.0, 1.0, size=(12, 2)) + [1.0, 0.0], axis=0)  # heading east, no loop back
    for pose in path[:-1] + rng.normal(0.0, 0.1, size=(11, 2)):
        f = PathFollower(path, lookahead=2.0, window=1e9)  # an unbounded window: the plain closest point
        assert np.allclose(f.update(pose), lookahead_point(path, pose, lookahead=2.0))


def test_progress_never_jumps_back_nor_ahead_where_the_path_comes_back():
    # out 3 m east and back 0.4 m north of it: at the start the way back is as close as the way out
    u = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 0.4], [0.0, 0.4]])
    f = PathFollower(u, lookahead=0.5)
    assert np.allclose(f.update([0.5, 0.25]), [1.0, 0.0])  # out, not back (the way back is 0.15 m nearer)
    f.update([2.9, 0.1])
    f.update([2.0, 0.4])  # on the way back
    assert 4.0 < f.s < 4.6
    assert f.update([2.0, 0.0])[1] == pytest.approx(0.4)  # closer to the way out, but progress stays


def test_done_at_the_end_only_after_driving_the_path():
    loop = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0], [0.0, 0.1]])  # ends 0.1 m from its start
    f = PathFollower(loop)
    assert not f.done([0.0, 0.0, 0.0])  # at the end's place, but the loop is not driven yet
    for p in loop[1:-1]:
        assert not f.done(p)
    assert f.done([0.05, 0.2]) and f.done(loop[-1])
    single = PathFollower([[1.0, 1.0]])  # a one-point path is a goal
    assert np.allclose(single.update([0.0, 0.0, 0.0]), [1.0, 1.0]) and single.done([1.1, 1.1]) is True
    assert not single.done([1.3, 1.3])


@pytest.mark.parametrize("path, words", [(np.zeros((0, 2)), "got shape (0, 2)"), ([[0.0, np.nan]], "finite"),
                                         ([1.0, 2.0], "got shape (2,)")])
def test_bad_paths_are_refused(path, words):
    with pytest.raises(ValueError, match=re.escape(words)):
        PathFollower(path)
    with pytest.raises(ValueError, match="lookahead: expected a distance >= 0 m"):
        PathFollower(L_PATH, lookahead=-1.0)


def test_the_follower_needs_numpy_only():
    """Imported alone, the follower (and the runtime) load neither the planner nor scikit-image."""
    code = ("import sys; import expertnav.deploy.runtime, expertnav.deploy.pathfollow; "
            "bad = [m for m in ('skimage', 'scipy', 'yaml', 'torch', 'expertnav.core.planning', "
            "'expertnav.core.worlds') if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
