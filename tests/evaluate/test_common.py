import numpy as np
import pytest

from expertnav.evaluate import expert_positions, l2_to_path


def test_l2():
    ref = np.stack([np.linspace(0, 5, 51), np.zeros(51)], axis=1)
    assert l2_to_path(ref, ref) == 0.0
    assert l2_to_path(ref + [0.0, 0.5], ref) == pytest.approx(0.5 * 51)
    assert l2_to_path(np.array([[0.0, 3.0], [5.0, -4.0]]), ref) == pytest.approx(7.0)


def test_l2_of_the_expert_itself_is_zero(setup):
    d = setup["demos"][0]
    xy = expert_positions(d)
    assert len(xy) == len(d) + 1  # + the pose the last command reached
    assert l2_to_path(xy, xy) == 0.0
