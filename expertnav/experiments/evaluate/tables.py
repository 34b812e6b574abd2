"""Tables 4 (action level) and 5 (trajectory level); definitions in :mod:`expertnav.experiments.evaluate`."""

from __future__ import annotations

from typing import Mapping, Optional, Sequence

import numpy as np

from expertnav.core.constants import MAX_EPISODE_STEPS, PAPER_COEFFICIENTS, action_to_command
from expertnav.experiments.evaluate.common import (END_NAMES, PolicyFn, _actions, _expert_reward, _f, _mean, _name, _sd,
                                       expert_positions, l2_to_path)
from expertnav.experiments.evaluate.rollouts import rollout_demos, skipped_phrase


def table4(policy: PolicyFn, demos: Sequence) -> dict:
    """Action level (Table 4): the policy on the state of every expert sample."""
    obs = np.concatenate([d.observations() for d in demos])
    arr = [d.arrays() for d in demos]
    v_e = np.concatenate([a["v"] for a in arr])
    w_e = np.concatenate([a["w"] for a in arr])
    vw = action_to_command(_actions(policy, obs))
    v_p, w_p = vw[:, 0], vw[:, 1]
    v_d = v_p - v_e
    w_d = np.abs(w_p) - np.abs(w_e)
    return {
        "samples": int(len(obs)), "files": len(demos),
        "v_delta_mean": _mean(v_d), "v_delta_sd": _sd(v_d),
        "w_delta_mean": _mean(w_d), "w_delta_sd": _sd(w_d),
        "mae_v": _mean(np.abs(v_d)), "mae_w": _mean(np.abs(w_p - w_e)), "mae_abs_w": _mean(np.abs(w_d)),
        "policy_v_mean": _mean(v_p), "policy_abs_w_mean": _mean(np.abs(w_p)),
        "expert_v_mean": _mean(v_e), "expert_abs_w_mean": _mean(np.abs(w_e)),
        "units": {"v": "m/s", "w": "rad/s"},
        "definition": "v_delta = v_policy - v_expert; w_delta = |w_policy| - |w_expert|; S.D. ddof=0",
    }


def expert_returns(demos: Sequence, reward_fn) -> np.ndarray:
    """Per file: the sum of the eq-18 rewards of its expert transitions (as the buffer E has them)."""
    from expertnav.method.demos.transitions import demo_transitions

    rew = demo_transitions(demos, reward_fn)["rew"].astype(np.float64)
    bounds = np.cumsum([0] + [len(d) for d in demos])
    return np.array([rew[bounds[k]:bounds[k + 1]].sum() for k in range(len(demos))])


def expert_row(demos: Sequence, reward_fn) -> dict:
    """The expert's own Table 5 column: steps, v and |w| (pooled over samples), r_ep per file."""
    arr = [d.arrays() for d in demos]
    v = np.concatenate([a["v"] for a in arr])
    aw = np.abs(np.concatenate([a["w"] for a in arr]))
    steps = np.array([len(d) for d in demos])
    r = expert_returns(demos, reward_fn)
    return {"episodes": len(demos), "steps_mean": _mean(steps), "steps_sd": _sd(steps),
            "r_ep_mean": _mean(r), "r_ep_sd": _sd(r), "v_mean": _mean(v), "v_sd": _sd(v),
            "abs_w_mean": _mean(aw), "abs_w_sd": _sd(aw)}


def aggregate_episodes(eps: Sequence[Mapping], vw: Sequence[np.ndarray]) -> dict:
    """Table 5 aggregates of per-episode records (definitions in :mod:`expertnav.experiments.evaluate`) and their commands."""
    n = len(eps)
    if n == 0:
        return {"episodes": 0}
    g = lambda k: np.array([e[k] for e in eps], dtype=np.float64)  # noqa: E731
    ends = [e["end"] for e in eps]
    allv = np.concatenate([c[:, 0] for c in vw]) if vw else np.zeros(0)
    allw = np.abs(np.concatenate([c[:, 1] for c in vw])) if vw else np.zeros(0)
    sd = g("step_delta")
    succ = np.array([e == "goal" for e in ends])
    return {
        "episodes": n,
        "step_delta_mean": _mean(sd), "step_delta_sd": _sd(sd),
        "step_delta_success_mean": _mean(sd[succ]) if succ.any() else None,
        "step_delta_success_sd": _sd(sd[succ]) if succ.any() else None,
        "steps_mean": _mean(g("steps")),
        "r_ep_mean": _mean(g("r_ep")), "r_ep_sd": _sd(g("r_ep")),
        "v_mean": _mean(allv), "v_sd": _sd(allv), "abs_w_mean": _mean(allw), "abs_w_sd": _sd(allw),
        "l2_mean": _mean(g("l2")), "l2_sd": _sd(g("l2")), "l2_total": _f(g("l2").sum()),
        "l2_success_mean": _mean(g("l2")[succ]) if succ.any() else None,
        "l2_success_sd": _sd(g("l2")[succ]) if succ.any() else None,
        "l2_per_step_mean": _mean(g("l2_per_step")),
        "path_length_mean": _mean(g("path_length")),
        "success": float(np.mean([e == "goal" for e in ends])),
        "collision": float(np.mean([e == "collision" for e in ends])),
        "timeout": float(np.mean([e == "timeout" for e in ends])),
    }


def table5(policy: PolicyFn, demos: Sequence, coefficients=None, sim_config=None,
           coefficients_source: Optional[str] = None) -> tuple[dict, list]:
    """Trajectory level (Table 5). Returns (the table dict with per-episode records, the raw
    rollouts per file for plotting, None where skipped). The expert's row is over the files rolled
    out, as the policy's is; a ValueError when no file can be. ``coefficients_source``: what the
    table says the r_ep coefficients are (default 'paper Table 3' without any, else 'given')."""
    reward_fn = _expert_reward(coefficients)
    runs, skipped = rollout_demos(policy, demos, sim_config=sim_config, reward_fn=reward_fn)
    kept = [i for i, r in enumerate(runs) if r is not None]
    if not kept:
        raise ValueError(f"no demo file can be replayed for Table 5: skipped {skipped_phrase(skipped)}")
    r_exp = dict(zip(kept, expert_returns([demos[i] for i in kept], reward_fn)))
    eps, vws = [], []
    for i in kept:
        d, r = demos[i], runs[i]
        ref = expert_positions(d)
        l2 = l2_to_path(r["path"][:, :2], ref)
        vw = r["vw"]
        eps.append({
            "file": _name(d, i), "world": d.world, "end": END_NAMES[r["end"]], "steps": r["steps"],
            "expert_steps": len(d), "step_delta": r["steps"] - len(d), "r_ep": r["r_ep"],
            "expert_r_ep": float(r_exp[i]),
            "v_mean": _mean(vw[:, 0]), "abs_w_mean": _mean(np.abs(vw[:, 1])),
            "l2": l2, "l2_per_step": l2 / len(r["path"]), "path_length": r["path_length"],
            "expert_path_length": float(np.hypot(*np.diff(ref, axis=0).T).sum()) if len(ref) > 1 else 0.0,
        })
        vws.append(vw)
    table = {
        "policy": aggregate_episodes(eps, vws),
        "expert": expert_row([demos[i] for i in kept], reward_fn),
        "coefficients": dict(PAPER_COEFFICIENTS if coefficients is None else coefficients),
        "coefficients_source": coefficients_source or ("paper Table 3" if coefficients is None else "given"),
        "max_steps": MAX_EPISODE_STEPS,
        "skipped": skipped,
        "units": {"v": "m/s", "w": "rad/s", "l2": "m (summed over positions)", "path_length": "m"},
        "episodes": eps,
    }
    return table, runs
