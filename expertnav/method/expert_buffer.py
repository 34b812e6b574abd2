"""The expert buffer E (section 4.2): every transition of the expert demonstrations, rewarded by
eq 18, fixed once built. The core mixes e_batch samples of it into every batch
(:class:`expertnav.core.replay.MixedSampler`)."""

from __future__ import annotations

from pathlib import Path
from typing import Union

from expertnav.core.nstep import nstep_episodes
from expertnav.core.replay import FixedBuffer


class ExpertBuffer(FixedBuffer):
    """Expert buffer E: every expert transition, fixed once built; it never evicts."""


def build_expert_buffer(demos_dir: Union[str, Path], reward_fn, n_step: int = 1, gamma: float = 0.99) -> ExpertBuffer:
    """E: every expert transition (h_i, h_{i+1}) of every file, rewarded by eq 18 (section 5.2);
    with ``n_step > 1``, the n-step transitions along each file (:func:`expertnav.core.nstep.nstep_episodes`)."""
    from expertnav.method.demos.io import load_demo_dir
    from expertnav.method.demos.transitions import demo_transitions

    t = demo_transitions(load_demo_dir(demos_dir), reward_fn)
    if n_step > 1:
        t = nstep_episodes(t, t["episode_end"], n_step, gamma)
    return ExpertBuffer.from_arrays(t["obs"], t["act"], t["rew"], t["next_obs"], t["done"], t.get("horizon"))
