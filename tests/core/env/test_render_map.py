"""Rendering a world over a map whose origin is not (0, 0): the map's cells and the robot where they are."""

import numpy as np

from expertnav.core.env import NavEnv
from expertnav.core.worlds import OccupancyGrid, World


def test_a_map_world_with_a_negative_origin_renders_in_place():
    """A 4 m x 3 m map at 0.05 m with its lower-left corner at (-2, -1): walls round it and a block
    at map x in [0.5, 1.0], y in [0.0, 0.5]. The frame shows the block's cells dark where (x - x0,
    y - y0) puts them, and the robot (blue) at its pose less the origin."""
    data = np.zeros((60, 80), np.int8)
    data[:2], data[-2:], data[:, :2], data[:, -2:] = 100, 100, 100, 100
    data[20:30, 50:60] = 100  # rows: y in [0.0, 0.5]; cols: x in [0.5, 1.0]
    grid = OccupancyGrid(data, 0.05, (-2.0, -1.0, 0.0))
    world = World(name="site", size=(4.0, 3.0), obstacles=(), origin=(-2.0, -1.0), grid=grid)
    env = NavEnv(world, render_mode="rgb_array")
    env.reset(seed=0, options={"start": [-1.0, 1.0, 0.0], "goal": [1.2, 1.5]})
    frame = env.render()
    s = 40.0
    assert frame.shape == (int(3.0 * s), int(4.0 * s), 3)

    def px(x, y):  # world point -> (row, col) of the frame
        return int((1.0 + 2.0 - (y + 1.0)) * s), int((x + 2.0) * s)

    dark = frame.max(axis=-1) < 120
    r, c = px(0.75, 0.25)
    assert dark[r - 5:r + 5, c - 5:c + 5].all()  # inside the block
    r, c = px(0.25, 0.25)
    assert not dark[r - 3:r + 3, c - 3:c + 3].any()  # free floor beside it
    blue = (frame[..., 2] > 200) & (frame[..., 0] < 80)
    rows, cols = np.nonzero(blue)
    assert blue.sum() > 50
    assert abs(rows.mean() - px(-1.0, 1.0)[0]) < 3 and abs(cols.mean() - px(-1.0, 1.0)[1]) < 3
