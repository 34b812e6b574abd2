"""A short simulated drive with the go-to-goal controller, saved as a picture."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from expertnav.core.controllers import go_to_goal
from expertnav.core.env.nav_env import NavEnv


def demo_drive(world: str = "training_arena", out: str | Path = "runs/drive.png", steps: int = 300,
               seed: int = 0) -> Path:
    """Drive to random goals for ``steps`` steps and write the last frame (map, trail, rays)."""
    from PIL import Image

    env = NavEnv(world, render_mode="rgb_array")
    obs, _ = env.reset(seed=seed)
    frame = env.render()
    for _ in range(steps):
        obs, _, term, trunc, _ = env.step(go_to_goal(obs[None])[0])
        frame = env.render()
        if term or trunc:
            obs, _ = env.reset()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.asarray(frame)).save(out)
    return out
