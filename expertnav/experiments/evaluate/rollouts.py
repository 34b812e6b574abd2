"""Deterministic rollouts of a policy from fixed start/goal pairs, and replays of demo files."""

from __future__ import annotations

import json
from collections import OrderedDict
from typing import Mapping, Optional, Sequence

import numpy as np

from expertnav.core.constants import action_to_command
from expertnav.experiments.evaluate.common import PolicyFn, _actions, _name, _sim_config


def rollout_fixed(policy: PolicyFn, world, starts: np.ndarray, goals: np.ndarray,
                  seeds: Optional[Sequence[int]] = None, sim_config=None, reward_fn=None) -> dict:
    """Run ``policy`` deterministically from fixed ``starts`` (N, 3) / ``goals`` (N, 2), all in
    one BatchSim of ``world``, until goal, collision or 500 steps.

    Returns ``end`` (N,) codes (1 goal, 2 collision, 3 timeout), ``steps`` (N,), ``paths`` (list
    of (steps+1, 3) poses, start included), ``vw`` (list of (steps, 2) executed commands),
    ``r_ep`` (N,) summed rewards of ``reward_fn`` (zeros without one), ``path_length`` (N,) m.
    """
    from expertnav.core.sim import BatchSim

    starts = np.asarray(starts, dtype=np.float64).reshape(-1, 3)
    goals = np.asarray(goals, dtype=np.float64).reshape(-1, 2)
    n = len(starts)
    sim = BatchSim(world, n, _sim_config(sim_config))
    seeds = list(range(n)) if seeds is None else [int(s) for s in seeds]
    obs = sim.reset(seeds=seeds, start=starts, goal=goals).copy()
    active = np.ones(n, dtype=bool)
    end = np.zeros(n, dtype=np.int64)
    steps = np.zeros(n, dtype=np.int64)
    r_ep = np.zeros(n)
    pose_hist, vw_hist = [sim.pose.copy()], []
    while active.any():
        a = _actions(policy, obs)
        res = sim.step(action_to_command(a))
        if reward_fn is not None:
            r = np.asarray(reward_fn(obs, res.vw, res.obs, res.goal, res.collision), dtype=np.float64)
            r_ep[active] += r[active]
        pose_hist.append(res.pose)
        vw_hist.append(res.vw)
        steps[active] += 1
        code = np.select([res.goal, res.collision, res.truncated], [1, 2, 3], 0)
        finished = active & (code > 0)
        end[finished] = code[finished]
        active &= ~finished
        obs = res.obs
    poses = np.stack(pose_hist)  # (S+1, N, 3)
    vws = np.stack(vw_hist)  # (S, N, 2)
    paths = [poses[: steps[i] + 1, i].copy() for i in range(n)]
    vw = [vws[: steps[i], i].copy() for i in range(n)]
    length = np.array([float(np.hypot(*np.diff(p[:, :2], axis=0).T).sum()) for p in paths])
    return {"end": end, "steps": steps, "paths": paths, "vw": vw, "r_ep": r_ep, "path_length": length}


def _layout_key(demo) -> str:
    return json.dumps([demo.world, demo.layout], sort_keys=True)


def _demo_worlds(demos: Sequence) -> tuple[list, list[dict]]:
    """Group ``demos`` by world + layout and load each group's world: ([(world, file indices)], the
    skipped files with the reason, for the groups whose world cannot be loaded)."""
    from expertnav.core.worlds import WorldError, load_world

    groups: "OrderedDict[str, list[int]]" = OrderedDict()
    for i, d in enumerate(demos):
        groups.setdefault(_layout_key(d), []).append(i)
    loaded, skipped = [], []
    for idx in groups.values():
        d0 = demos[idx[0]]
        try:
            loaded.append((load_world(d0.world).with_obstacles(d0.layout_obstacles()), idx))
        except WorldError as e:
            skipped += [{"file": _name(demos[i], i), "reason": f"world {d0.world!r}: {e}"} for i in idx]
    return loaded, skipped


def skipped_phrase(skipped: Sequence[Mapping]) -> str:
    """'N file(s) (first reason: FILE: REASON)' for the files Table 5 could not replay."""
    if not skipped:
        return "0 files"
    first = skipped[0]
    return f"{len(skipped)} file{'s' if len(skipped) != 1 else ''} (first reason: {first['file']}: {first['reason']})"


def check_replayable(demos: Sequence) -> list[dict]:
    """The files of ``demos`` that Table 5 cannot replay (their world does not load), as
    :func:`rollout_demos` skips them; a ValueError when that is every file."""
    loaded, skipped = _demo_worlds(demos)
    if not loaded:
        raise ValueError(f"no demo file can be replayed for Table 5: skipped {skipped_phrase(skipped)}")
    return skipped


def rollout_demos(policy: PolicyFn, demos: Sequence, sim_config=None, reward_fn=None) -> tuple[list, list]:
    """Replay every demo's start/goal/layout with ``policy``: one BatchSim per distinct world +
    layout (one env per file). Returns (per-file results in the order of ``demos``, None for a file
    whose world cannot be loaded; the list of skipped files with the reason)."""
    loaded, skipped = _demo_worlds(demos)
    out: list = [None] * len(demos)
    for world, idx in loaded:
        seeds = [demos[i].world_seed if demos[i].world_seed is not None else i for i in idx]
        res = rollout_fixed(policy, world, [demos[i].start for i in idx], [demos[i].goal for i in idx],
                            seeds=seeds, sim_config=sim_config, reward_fn=reward_fn)
        for j, i in enumerate(idx):
            out[i] = {"world": world, "end": int(res["end"][j]), "steps": int(res["steps"][j]),
                      "path": res["paths"][j], "vw": res["vw"][j], "r_ep": float(res["r_ep"][j]),
                      "path_length": float(res["path_length"][j])}
    return out, skipped
