"""Pure pursuit (Coulter 1992): the arc to the goal point, the turn-rate limit, a point behind."""

import math

import numpy as np
import pytest

from expertnav.core.controllers import pure_pursuit
from expertnav.core.sim.core import unicycle


def test_straight_ahead_and_the_arc_through_a_point_to_the_side():
    vw = pure_pursuit(np.array([[0.0, 0.0, 0.0], [1.0, 1.0, math.pi / 2]]), np.array([[1.0, 0.0], [1.0, 2.0]]))
    np.testing.assert_allclose(vw, [[0.5, 0.0], [0.5, 0.0]], atol=1e-12)
    # a point 0.6 m ahead and 0.3 m to the left: curvature 2 y / l^2 = 0.6 / 0.45
    v, w = pure_pursuit(np.array([0.0, 0.0, 0.0]), np.array([0.6, 0.3]), v=0.3)[0]
    assert v == pytest.approx(0.3) and w == pytest.approx(0.3 * 0.6 / 0.45)
    # driving that arc for its length reaches the point
    pose = np.array([[0.0, 0.0, 0.0]])
    gamma = 0.6 / 0.45
    arc = 2.0 * math.asin(gamma * math.hypot(0.6, 0.3) / 2.0) / gamma
    pose = unicycle(pose, np.array([0.3]), np.array([w]), dt=arc / 0.3)
    np.testing.assert_allclose(pose[0, :2], [0.6, 0.3], atol=1e-9)


def test_a_sharp_turn_slows_to_the_turn_rate_limit_and_a_point_behind_turns_on_the_spot():
    v, w = pure_pursuit(np.array([0.0, 0.0, 0.0]), np.array([0.4, -0.5]), v=0.5, w_max=1.0)[0]
    gamma = 2 * -0.5 / 0.41
    assert w == pytest.approx(-1.0) and v == pytest.approx(1.0 / abs(gamma))
    np.testing.assert_allclose(pure_pursuit(np.array([0.0, 0.0, 0.0]), np.array([-1.0, 0.2]))[0], [0.0, 1.0])
    np.testing.assert_allclose(pure_pursuit(np.array([0.0, 0.0, 0.0]), np.array([-1.0, -0.2]))[0], [0.0, -1.0])
    # more than 60 degrees off the heading: on the spot too (a start facing away from the path)
    np.testing.assert_allclose(pure_pursuit(np.array([0.0, 0.0, 0.0]), np.array([0.1, 0.5]))[0], [0.0, 1.0])
    assert pure_pursuit(np.array([0.0, 0.0, 0.0]), np.array([0.1, 0.5]), spin_above=math.pi / 2)[0, 0] > 0
