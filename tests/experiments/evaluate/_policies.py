"""Policies the evaluation tests run: a fixed actor, and an open-loop replay of the demos."""

import numpy as np
import torch

from expertnav.core.constants import command_to_action


def actor_policy(actor):
    def fn(obs):
        with torch.no_grad():
            return actor(torch.as_tensor(obs, dtype=torch.float32)).numpy().astype(np.float64)

    return fn


def replay_policy(demos):
    """Open-loop replay of every demo's own commands (env i = demo i), then stop."""
    acts = [command_to_action(np.stack([d.arrays()["v"], d.arrays()["w"]], axis=1)) for d in demos]
    t = [0]

    def fn(obs):
        out = np.tile([-1.0, 0.0], (len(obs), 1))
        for i, a in enumerate(acts):
            if t[0] < len(a):
                out[i] = a[t[0]]
        t[0] += 1
        return out

    return fn
