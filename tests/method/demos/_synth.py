"""Synthetic demonstrations for the tests (no simulator needed)."""

from __future__ import annotations

import numpy as np

from expertnav.method.demos import Demo

CUBE = {"type": "box", "center": [3.0, 2.0], "size": [0.5, 0.5], "yaw": 0.3, "height": 0.5}


def synthetic_demo(T: int = 30, seed: int = 0, world: str = "expert_hall", source: str = "scripted",
                   layout=(CUBE,), start=(1.0, 1.0, 0.2), goal=(5.0, 3.0)) -> Demo:
    """A robot moving on a straight line from ``start`` towards ``goal`` with random scans."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 0.8, T)[:, None]
    xy = (1 - s) * np.asarray(start[:2]) + s * np.asarray(goal)
    yaw = np.full((T, 1), start[2]) + rng.normal(0, 0.05, (T, 1))
    pose = np.hstack([xy, yaw])
    scan = rng.uniform(0.4, 10.0, (T, 180))
    scan[:, 10] = 10.0  # a beam at the range limit
    v = rng.uniform(0.2, 1.0, T)
    w = rng.uniform(-1.0, 1.0, T)
    return Demo.from_arrays(world=world, source=source, goal=goal, pose=pose, scan=scan, v=v, w=w, world_seed=seed,
                            start=start, layout=layout)
