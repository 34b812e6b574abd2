"""Expert transitions (h_i, h_{i+1}) of demonstration files, rewarded by eq 18 (section 5.2).

Each file gives T transitions: sample i's state, the expert's command from it (stored in actor
space, a0 = 2 v - 1, a1 = w), the reward of ``reward_fn`` and sample i+1's state. The last sample
is the one whose command reached the goal: its transition is terminal with r_g (the paper: "the
final iteration in each file is assumed to reach the goal"); its next state is the goal state kept
in ``meta["final"]`` when the file has it, else the sample itself (a terminal next state is never
bootstrapped, so it does not enter the target).
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from expertnav.core.constants import N_BAGS, OBS_DIM, command_to_action


def _final_obs(demo, obs_last: np.ndarray) -> np.ndarray:
    fin = (demo.meta or {}).get("final")
    out = obs_last.copy()
    if fin:
        out[:N_BAGS] = np.asarray(fin["lidar"], dtype=np.float32)
        out[N_BAGS] = fin["delta"]
        out[N_BAGS + 1] = fin["theta"]
        last = demo.samples[-1]
        out[N_BAGS + 2], out[N_BAGS + 3] = last.v, last.w
    return out


def demo_transitions(demos: Sequence, reward_fn: Callable) -> dict[str, np.ndarray]:
    """All transitions of ``demos``, file after file: obs (M, 24), act (M, 2), rew (M,),
    next_obs (M, 24), done (M,) float32 (1 for each file's last transition, the goal, and for any
    transition into a collision, l_min < 0.3 m, eq 18), and episode_end (M,) bool: True where done
    is, so that n-step sums (:func:`expertnav.core.nstep.nstep_episodes`) stop at a collision inside a
    file (a real robot's bag may hold one; recorded demos drop colliding episodes)."""
    obs_l, act_l, next_l, goal_l = [], [], [], []
    for d in demos:
        obs = d.observations()
        a = d.arrays()
        nxt = np.empty_like(obs)
        nxt[:-1] = obs[1:]
        nxt[-1] = _final_obs(d, obs[-1])
        goal = np.zeros(len(obs), dtype=bool)
        goal[-1] = True
        obs_l.append(obs)
        act_l.append(command_to_action(np.stack([a["v"], a["w"]], axis=1)).astype(np.float32))
        next_l.append(nxt)
        goal_l.append(goal)
    if not obs_l:
        raise ValueError("no demonstrations to build transitions from")
    obs, act, nxt, goal = (np.concatenate(x) for x in (obs_l, act_l, next_l, goal_l))
    vw = np.stack([(act[:, 0] + 1.0) / 2.0, act[:, 1]], axis=1).astype(np.float64)
    collision = (nxt[:, :N_BAGS].min(axis=1) < 0.3) & ~goal
    rew = np.asarray(reward_fn(obs, vw, nxt, goal, collision), dtype=np.float32)
    done = (goal | collision).astype(np.float32)
    assert obs.shape[1] == OBS_DIM
    return {"obs": obs, "act": act, "rew": rew, "next_obs": nxt, "done": done, "episode_end": goal | collision}
