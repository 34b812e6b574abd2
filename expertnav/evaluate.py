"""Evaluation of a policy against expert demonstrations: Tables 4-5, Figures 4-5, generalization.

``evaluate_run(RUN_DIR, demos)`` loads ``RUN_DIR/checkpoints/latest.pt`` and calls
:func:`evaluate_policy`, which writes into ``RUN_DIR/eval/`` (or any ``out_dir``)::

    table4.json            action level (paper Table 4)
    table5.json            trajectory level (paper Table 5), per file and aggregated, + the expert's row
    scenarios.json         the scenarios/ worlds: policy vs the scripted expert (Figure 5)
    generalization.json    success / collision / timeout on random pairs in an unseen world
    summary.json           everything above without the per-file lists (what the functions return)
    trajectories.npz       policy and expert positions of every Table 5 episode (for replotting)
    fig4_trajectories.png  policy over expert paths on the map, a grid of examples (Figure 4)
    fig5_scenarios.png     policy (and scripted expert) on every scenario world (Figure 5)

Definitions (SPEC "Evaluation (Tables 4-5)"). Executed units: v = (a0 + 1) / 2 m/s, w = a1 rad/s
(the actor output clipped to [-1, 1] first, as the simulator clips the command).

Table 4: the deterministic policy is run on the observation of every expert sample (all files
pooled); v_delta = v_policy - v_expert, w_delta = |w_policy| - |w_expert|. Reported: mean and S.D.
of each, the mean absolute errors ``mae_v`` = mean |v_policy - v_expert|, ``mae_w`` = mean
|w_policy - w_expert| (signed w, so turning the wrong way counts) and ``mae_abs_w`` = mean |w_delta|,
and the sample count.

Table 5: every file whose world can be loaded is replayed from its start pose and goal in
``load_world(demo.world).with_obstacles(demo.layout_obstacles())``; files with the same world
and layout share one :class:`~expertnav.sim.BatchSim` (one env per file). An episode ends at the
goal, a collision or 500 steps. Per episode: ``step_delta`` = steps_policy - steps_expert (steps
= commands executed; the expert's = its number of samples), ``r_ep`` = sum of the eq-18 rewards
of its transitions with the expert-feature immediate reward (the checkpoint's coefficients, or
Table 3 when it has none), mean v and mean |w| of the executed commands, ``l2`` = sum over the
policy positions (start included) of the distance to the nearest expert position (the samples'
poses plus the pose the last command reached, ``meta["final"]``). Aggregates: mean and S.D. over
episodes (``l2_total`` the sum), v and |w| mean and S.D. pooled over all steps of all episodes
(as the Expert column of the paper, whose S.D. is over samples), and the end rates, which sum to
1. Every S.D. is the population one (ddof = 0). The paper does not say how failed episodes enter
step_delta; here every episode does, and ``step_delta_success_mean`` is over successes only.

Generalization: :func:`expertnav.rollout.rollout_pairs` on ``episodes`` random start/goal pairs
(fixed seed :data:`GENERALIZATION_SEED`, the world's own spawn distances) in a world the policy
did not train in: 'expert_hall' unless it trained there, else 'training_arena'.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
from collections import OrderedDict
from pathlib import Path
from typing import Any, Callable, Mapping, Optional, Sequence

import numpy as np

from expertnav.config import SimConfig
from expertnav.constants import MAX_EPISODE_STEPS, PAPER_COEFFICIENTS, action_to_command

PolicyFn = Callable[[np.ndarray], np.ndarray]  #: obs (N, 24) float32 -> actor-space actions (N, 2)
END_NAMES = {1: "goal", 2: "collision", 3: "timeout"}
GENERALIZATION_SEED = 20221010  #: seed of the generalization pairs (env i seeded seed + i)
END_STYLE = {"goal": ("tab:blue", "o"), "collision": ("tab:red", "X"), "timeout": ("tab:orange", "s")}


# ---------------------------------------------------------------------------------------------
# small helpers


def _f(x) -> Optional[float]:
    """float, or None for NaN / inf (JSON has no NaN)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _mean(x) -> Optional[float]:
    x = np.asarray(x, dtype=np.float64)
    return _f(x.mean()) if x.size else None


def _sd(x) -> Optional[float]:
    x = np.asarray(x, dtype=np.float64)
    return _f(x.std()) if x.size else None


def _write_json(obj: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    tmp.replace(path)
    return path


def as_policy(policy: Any) -> PolicyFn:
    """A callable obs (N, 24) -> actions (N, 2) (NumPy, float64). A ``torch.nn.Module`` (an
    :class:`~expertnav.agents.networks.Actor`) is wrapped to run without gradients on the CPU."""
    try:
        import torch
    except ImportError:  # pragma: no cover - torch is a dependency
        torch = None
    if torch is not None and isinstance(policy, torch.nn.Module):
        actor = policy.eval()
        dev = next(actor.parameters()).device

        def fn(obs: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                x = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=dev)
                return actor(x).cpu().numpy().astype(np.float64)

        return fn
    if not callable(policy):
        raise TypeError(f"policy must be a callable obs (N, 24) -> actions (N, 2), got {type(policy).__name__}")
    return policy


@contextlib.contextmanager
def _torch_threads(n: Optional[int]):
    """Run with ``n`` torch threads (restored after). A batch of a few hundred observations
    through the actor is far faster on one thread than on several contended ones."""
    if not n:
        yield
        return
    import torch

    old = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(old)


def _actions(policy: PolicyFn, obs: np.ndarray) -> np.ndarray:
    a = np.asarray(policy(obs), dtype=np.float64).reshape(len(obs), 2)
    if not np.all(np.isfinite(a)):
        raise ValueError("the policy returned non-finite actions")
    return np.clip(a, -1.0, 1.0)


def load_policy(run_dir: str | Path) -> tuple[PolicyFn, dict]:
    """The deterministic actor of ``RUN_DIR/checkpoints/latest.pt`` (or a ``.pt`` file) as a
    policy callable, and the checkpoint's meta (``config``, ``coefficients``, ...)."""
    from expertnav.checkpoint import load_actor

    actor, meta = load_actor(run_dir)
    return as_policy(actor), meta


def _load_demos(demos) -> list:
    from expertnav.demos.io import load_demo_dir

    if isinstance(demos, (str, Path)):
        demos = load_demo_dir(demos)
    demos = list(demos)
    if not demos:
        raise ValueError("no demonstrations to evaluate against")
    return demos


def _sim_config(sim_config) -> SimConfig:
    if sim_config is None:
        cfg = SimConfig()
    elif isinstance(sim_config, SimConfig):
        cfg = sim_config
    else:
        from expertnav.config import from_dict

        cfg = from_dict(SimConfig, dict(sim_config), where="config.env.sim")
    return dataclasses.replace(cfg, max_steps=MAX_EPISODE_STEPS)


def _name(demo, i: int) -> str:
    return Path(demo.path).name if getattr(demo, "path", None) else f"demo[{i}]"


def expert_positions(demo) -> np.ndarray:
    """(T or T+1, 2) positions of an expert file: every sample's pose and, when the file has
    ``meta["final"]``, the pose its last command reached."""
    xy = np.asarray([s.pose[:2] for s in demo.samples], dtype=np.float64).reshape(-1, 2)
    fin = (demo.meta or {}).get("final")
    if fin and "pose" in fin:
        xy = np.vstack([xy, np.asarray(fin["pose"], dtype=np.float64)[:2]])
    return xy


def l2_to_path(points: np.ndarray, reference: np.ndarray) -> float:
    """Sum over ``points`` (P, 2) of the distance (m) to the nearest point of ``reference`` (R, 2)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    r = np.asarray(reference, dtype=np.float64).reshape(-1, 2)
    if p.size == 0:
        return 0.0
    total = 0.0
    for k in range(0, len(p), 256):  # chunks keep the (P, R) distance matrix small
        d = np.hypot(p[k:k + 256, None, 0] - r[None, :, 0], p[k:k + 256, None, 1] - r[None, :, 1])
        total += float(d.min(axis=1).sum())
    return total


def _expert_reward(coefficients: Optional[Mapping[str, float]]):
    from expertnav.rewards import make_reward

    return make_reward("expert", dict(PAPER_COEFFICIENTS if coefficients is None else coefficients))


# ---------------------------------------------------------------------------------------------
# rollouts from fixed start/goal pairs


def rollout_fixed(policy: PolicyFn, world, starts: np.ndarray, goals: np.ndarray,
                  seeds: Optional[Sequence[int]] = None, sim_config=None, reward_fn=None) -> dict:
    """Run ``policy`` deterministically from fixed ``starts`` (N, 3) / ``goals`` (N, 2), all in
    one BatchSim of ``world``, until goal, collision or 500 steps.

    Returns ``end`` (N,) codes (1 goal, 2 collision, 3 timeout), ``steps`` (N,), ``paths`` (list
    of (steps+1, 3) poses, start included), ``vw`` (list of (steps, 2) executed commands),
    ``r_ep`` (N,) summed rewards of ``reward_fn`` (zeros without one), ``path_length`` (N,) m.
    """
    from expertnav.sim import BatchSim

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


def rollout_demos(policy: PolicyFn, demos: Sequence, sim_config=None, reward_fn=None) -> tuple[list, list]:
    """Replay every demo's start/goal/layout with ``policy``: one BatchSim per distinct world +
    layout (one env per file). Returns (per-file results in the order of ``demos``, None for a file
    whose world cannot be loaded; the list of skipped files with the reason)."""
    from expertnav.worlds import WorldError, load_world

    groups: "OrderedDict[str, list[int]]" = OrderedDict()
    for i, d in enumerate(demos):
        groups.setdefault(_layout_key(d), []).append(i)
    out: list = [None] * len(demos)
    skipped = []
    for idx in groups.values():
        d0 = demos[idx[0]]
        try:
            world = load_world(d0.world).with_obstacles(d0.layout_obstacles())
        except WorldError as e:
            skipped += [{"file": _name(demos[i], i), "reason": f"world {d0.world!r}: {e}"} for i in idx]
            continue
        seeds = [demos[i].world_seed if demos[i].world_seed is not None else i for i in idx]
        res = rollout_fixed(policy, world, [demos[i].start for i in idx], [demos[i].goal for i in idx],
                            seeds=seeds, sim_config=sim_config, reward_fn=reward_fn)
        for j, i in enumerate(idx):
            out[i] = {"world": world, "end": int(res["end"][j]), "steps": int(res["steps"][j]),
                      "path": res["paths"][j], "vw": res["vw"][j], "r_ep": float(res["r_ep"][j]),
                      "path_length": float(res["path_length"][j])}
    return out, skipped


# ---------------------------------------------------------------------------------------------
# Table 4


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


# ---------------------------------------------------------------------------------------------
# Table 5


def expert_returns(demos: Sequence, reward_fn) -> np.ndarray:
    """Per file: the sum of the eq-18 rewards of its expert transitions (as the buffer E has them)."""
    from expertnav.demos.transitions import demo_transitions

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
    """Table 5 aggregates of per-episode records (see the module docstring) and their commands."""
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
        "steps_mean": _mean(g("steps")),
        "r_ep_mean": _mean(g("r_ep")), "r_ep_sd": _sd(g("r_ep")),
        "v_mean": _mean(allv), "v_sd": _sd(allv), "abs_w_mean": _mean(allw), "abs_w_sd": _sd(allw),
        "l2_mean": _mean(g("l2")), "l2_sd": _sd(g("l2")), "l2_total": _f(g("l2").sum()),
        "l2_per_step_mean": _mean(g("l2_per_step")),
        "path_length_mean": _mean(g("path_length")),
        "success": float(np.mean([e == "goal" for e in ends])),
        "collision": float(np.mean([e == "collision" for e in ends])),
        "timeout": float(np.mean([e == "timeout" for e in ends])),
    }


def table5(policy: PolicyFn, demos: Sequence, coefficients=None, sim_config=None) -> tuple[dict, list]:
    """Trajectory level (Table 5). Returns (the table dict with per-episode records, the raw
    rollouts per file for plotting, None where skipped)."""
    reward_fn = _expert_reward(coefficients)
    runs, skipped = rollout_demos(policy, demos, sim_config=sim_config, reward_fn=reward_fn)
    r_exp = expert_returns(demos, reward_fn)
    eps, vws = [], []
    for i, (d, r) in enumerate(zip(demos, runs)):
        if r is None:
            continue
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
        "expert": expert_row(demos, reward_fn),
        "coefficients": dict(PAPER_COEFFICIENTS if coefficients is None else coefficients),
        "coefficients_source": "checkpoint" if coefficients is not None else "paper Table 3",
        "max_steps": MAX_EPISODE_STEPS,
        "skipped": skipped,
        "units": {"v": "m/s", "w": "rad/s", "l2": "m (summed over positions)", "path_length": "m"},
        "episodes": eps,
    }
    return table, runs


# ---------------------------------------------------------------------------------------------
# scenarios (Figure 5) and generalization


def scripted_expert_path(world, seed: int = 0, sim_config=None) -> Optional[dict]:
    """Drive the scripted expert from the world's fixed start to its goal; poses (T+1, 3) and the
    outcome, or None when it has no path."""
    from expertnav.demos.record import Recorder
    from expertnav.demos.scripted import ScriptedExpert
    from expertnav.sim import BatchSim

    sim = BatchSim(world, 1, _sim_config(sim_config))
    kw = {}
    if world.start is not None and world.goal is not None:
        kw = {"start": np.asarray([world.start]), "goal": np.asarray([world.goal])}
    sim.reset(seeds=[seed], **kw)
    rec = Recorder(sim, source="scripted", world=world.name, world_seed=seed)
    drv = ScriptedExpert(world)
    if not drv.reset(rec.start, rec.goal, sim.layout(0), seed=seed):
        return None
    while rec.outcome is None:
        rec.step(drv.act(rec.state()))
    poses = np.vstack([rec.arrays()["pose"], sim.pose[0:1]])
    return {"path": poses, "end": rec.outcome, "steps": len(rec)}


def evaluate_scenarios(policy: PolicyFn, names: Optional[Sequence[str]] = None, sim_config=None,
                       coefficients=None, with_expert: bool = True) -> list[dict]:
    """Every ``scenarios/`` world from its fixed start/goal: the policy's rollout and, with
    ``with_expert``, the scripted expert's path and the policy's L2 to it."""
    from expertnav.worlds import load_world, scenario_names

    reward_fn = _expert_reward(coefficients)
    out = []
    for name in (scenario_names() if names is None else names):
        world = load_world(name)
        if world.start is None or world.goal is None:
            continue
        r = rollout_fixed(policy, world, [world.start], [world.goal], seeds=[0], sim_config=sim_config,
                          reward_fn=reward_fn)
        rec = {"world": name, "end": END_NAMES[int(r["end"][0])], "steps": int(r["steps"][0]),
               "r_ep": float(r["r_ep"][0]), "path_length": float(r["path_length"][0]),
               "v_mean": _mean(r["vw"][0][:, 0]), "abs_w_mean": _mean(np.abs(r["vw"][0][:, 1])),
               "_world": world, "_path": r["paths"][0]}
        if with_expert:
            try:
                ex = scripted_expert_path(world, sim_config=sim_config)
            except Exception as e:  # the expert is optional: never let it break an evaluation
                ex, rec["expert_error"] = None, f"{type(e).__name__}: {e}"
            if ex is not None:
                rec.update(expert_end=ex["end"], expert_steps=ex["steps"],
                           step_delta=rec["steps"] - ex["steps"],
                           l2=l2_to_path(r["paths"][0][:, :2], ex["path"][:, :2]), _expert_path=ex["path"])
        out.append(rec)
    return out


def default_generalization_world(train_world: Optional[str]) -> str:
    """'expert_hall' unless the policy trained there, else 'training_arena'."""
    return "training_arena" if train_world is not None and Path(str(train_world)).stem == "expert_hall" \
        else "expert_hall"


def generalization(policy: PolicyFn, world: str, episodes: int = 100, seed: int = GENERALIZATION_SEED,
                   sim_config=None) -> dict:
    """success / collision / timeout, mean steps and mean path length on ``episodes`` random pairs
    (the world's own spawn distances)."""
    from expertnav.rollout import rollout_pairs

    res = rollout_pairs(policy, world, episodes=episodes, seed=seed, goal_distance=None,
                        sim_config=_sim_config(sim_config))
    return {"world": str(world), "episodes": int(episodes), "seed": int(seed),
            **{k: res[k] for k in ("success", "collision", "timeout", "mean_steps", "mean_path_length")}}


# ---------------------------------------------------------------------------------------------
# figures


def _zoom(ax, world, pts: np.ndarray, pad: float = 1.0, min_span: float = 4.0) -> None:
    lo, hi = pts.min(axis=0) - pad, pts.max(axis=0) + pad
    c, span = (lo + hi) / 2, np.maximum(hi - lo, min_span)
    W, H = world.size
    lo = np.maximum(c - span / 2, [-0.3, -0.3])
    hi = np.minimum(c + span / 2, [W + 0.3, H + 0.3])
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])


def _legend_handles():
    from matplotlib.lines import Line2D

    return [Line2D([], [], color="k", ls="--", lw=1.4, label="expert"),
            Line2D([], [], color="tab:blue", lw=1.8, label="policy, reached goal"),
            Line2D([], [], color="tab:red", lw=1.8, label="policy, failed"),
            Line2D([], [], color="tab:green", marker="o", ls="", label="start"),
            Line2D([], [], color="tab:red", marker="*", ms=11, ls="", label="goal"),
            Line2D([], [], color="tab:red", marker="X", ms=8, ls="", label="collision"),
            Line2D([], [], color="tab:orange", marker="s", ms=7, ls="", label="timeout")]


def _draw_episode(ax, path: np.ndarray, end: str, expert: Optional[np.ndarray], start, goal) -> None:
    from expertnav.plotting import GOAL_COLOR, draw_pose

    if expert is not None and len(expert):
        ax.plot(expert[:, 0], expert[:, 1], "--", color="k", lw=1.4, zorder=6)
    color = "tab:blue" if end == "goal" else END_STYLE[end][0]
    ax.plot(path[:, 0], path[:, 1], "-", color=color, lw=1.8, zorder=7)
    if end != "goal":
        ax.plot([path[-1, 0]], [path[-1, 1]], END_STYLE[end][1], color=END_STYLE[end][0], ms=9, zorder=8,
                mec="k", mew=0.5)
    draw_pose(ax, start)
    ax.plot([goal[0]], [goal[1]], "*", color=GOAL_COLOR, ms=13, zorder=8, mec="k", mew=0.4)


def _new_grid(n: int, ncols: int, cell: float = 3.6):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ncols = max(1, min(ncols, n))
    nrows = max(1, math.ceil(n / ncols))
    fig = Figure(figsize=(cell * ncols + 0.4, cell * nrows + 1.0))
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(nrows, ncols, k + 1) for k in range(nrows * ncols)]
    for ax in axes[n:]:
        ax.axis("off")
    return fig, axes


def pick_examples(eps: Sequence[Mapping], k: int = 9) -> list[int]:
    """Indices of up to ``k`` episodes to show: failures first (at least a third of the grid when
    there are any), then successes spread over the L2 ranking (best ... worst)."""
    fail = [i for i, e in enumerate(eps) if e["end"] != "goal"]
    succ = sorted((i for i, e in enumerate(eps) if e["end"] == "goal"), key=lambda i: eps[i]["l2"])
    k = min(k, len(eps))
    n_fail = min(len(fail), max(k // 3, k - len(succ)))
    chosen = fail[:n_fail]
    m = k - n_fail
    if m > 0 and succ:
        pos = np.unique(np.round(np.linspace(0, len(succ) - 1, m)).astype(int))
        chosen += [succ[p] for p in pos]
    return chosen


def plot_fig4(eps: Sequence[Mapping], runs: Sequence, demos: Sequence, out_png: str | Path,
              label: str = "policy", k: int = 9) -> Path:
    """Figure 4: policy trajectories over the expert's on the map, a grid of up to ``k`` files."""
    from expertnav.plotting import draw_world
    from expertnav.worlds import load_world

    by_file = {}
    for i, (d, r) in enumerate(zip(demos, runs)):
        if r is not None:
            by_file[_name(d, i)] = (d, r)
    chosen = pick_examples(eps, k)
    fig, axes = _new_grid(max(1, len(chosen)), 3)
    base_worlds: dict = {}
    for ax, ei in zip(axes, chosen):
        e = eps[ei]
        d, r = by_file[e["file"]]
        if d.world not in base_worlds:
            base_worlds[d.world] = load_world(d.world)
        world = base_worlds[d.world]
        draw_world(ax, world, layout=d.layout)
        ref = expert_positions(d)
        _draw_episode(ax, r["path"], e["end"], ref, d.start, d.goal)
        _zoom(ax, world, np.vstack([ref, r["path"][:, :2]]))
        ax.set_title(f"{e['file']}: {e['end']}\nsteps {e['steps']} vs {e['expert_steps']}, L2 {e['l2']:.1f} m",
                     fontsize=8.5)
        ax.tick_params(labelsize=7)
        ax.xaxis.label.set_size(8)
        ax.yaxis.label.set_size(8)
    if not chosen:
        axes[0].text(0.5, 0.5, "no episode to show", ha="center", va="center", transform=axes[0].transAxes)
    fig.suptitle(f"Fig. 4 - {label} (solid) vs expert (dashed) from the expert files' start and goal",
                 fontsize=11)
    return _save_figure(fig, out_png, margin=0.04)


def _save_figure(fig, out_png: str | Path, margin: float) -> Path:
    """Shared legend at the bottom, layout inside ``margin`` top and bottom, PNG at 110 dpi."""
    fig.legend(handles=_legend_handles(), loc="lower center", ncol=7 if fig.get_figwidth() > 8 else 3,
               fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, margin, 1, 1 - margin))
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=110)
    return out_png


def plot_fig5(scen: Sequence[Mapping], out_png: str | Path, label: str = "policy") -> Path:
    """Figure 5: the policy (and the scripted expert, dashed) on every scenario world."""
    from expertnav.plotting import draw_world

    fig, axes = _new_grid(max(1, len(scen)), 3)
    for ax, s in zip(axes, scen):
        world = s["_world"]
        draw_world(ax, world)
        _draw_episode(ax, s["_path"], s["end"], s.get("_expert_path"), world.start, world.goal)
        extra = f", expert {s['expert_steps']} ({s['expert_end']}), L2 {s['l2']:.1f} m" if "l2" in s else ""
        ax.set_title(f"{s['world']}\n{s['end']} in {s['steps']} steps{extra}", fontsize=8.5)
        ax.tick_params(labelsize=7)
        ax.xaxis.label.set_size(8)
        ax.yaxis.label.set_size(8)
    if not scen:
        axes[0].text(0.5, 0.5, "no scenario worlds", ha="center", va="center", transform=axes[0].transAxes)
    fig.suptitle(f"Fig. 5 - {label} (solid) in unseen scenarios; scripted expert dashed", fontsize=11)
    return _save_figure(fig, out_png, margin=0.05)


# ---------------------------------------------------------------------------------------------
# the whole evaluation


def _fmt(x, spec: str = ".2f") -> str:
    return "-" if x is None else format(x, spec)


def format_summary(summary: Mapping) -> str:
    """The short table printed by :func:`evaluate_policy`."""
    t4, t5 = summary["table4"], summary["table5"]
    p, e = t5["policy"], t5["expert"]
    g = summary["generalization"]
    lines = [
        f"evaluation of {summary['label']} -> {summary['out_dir']}",
        f"Table 4 ({t4['samples']} samples): v_delta {_fmt(t4['v_delta_mean'])} +- {_fmt(t4['v_delta_sd'])} m/s, "
        f"w_delta {_fmt(t4['w_delta_mean'])} +- {_fmt(t4['w_delta_sd'])} rad/s "
        f"(MAE v {_fmt(t4['mae_v'])}, w {_fmt(t4['mae_w'])})",
        f"Table 5 ({p.get('episodes', 0)} episodes){'':8s}{'policy':>14s}{'expert':>14s}",
    ]
    if p.get("episodes"):
        rows = [("step_delta", f"{_fmt(p['step_delta_mean'])} +- {_fmt(p['step_delta_sd'], '.1f')}", "-"),
                ("r_ep", f"{_fmt(p['r_ep_mean'])} +- {_fmt(p['r_ep_sd'], '.1f')}",
                 f"{_fmt(e['r_ep_mean'])} +- {_fmt(e['r_ep_sd'], '.1f')}"),
                ("v (m/s)", f"{_fmt(p['v_mean'])} +- {_fmt(p['v_sd'])}", f"{_fmt(e['v_mean'])} +- {_fmt(e['v_sd'])}"),
                ("|w| (rad/s)", f"{_fmt(p['abs_w_mean'])} +- {_fmt(p['abs_w_sd'])}",
                 f"{_fmt(e['abs_w_mean'])} +- {_fmt(e['abs_w_sd'])}"),
                ("L2 (m)", f"{_fmt(p['l2_mean'])} +- {_fmt(p['l2_sd'], '.1f')}", "-"),
                ("sum L2 (m)", _fmt(p["l2_total"]), "-"),
                ("succ/coll/tout", f"{p['success']:.0%}/{p['collision']:.0%}/{p['timeout']:.0%}", "100%/0%/0%")]
        lines += [f"  {name:14s}{a:>22s}{b:>16s}" for name, a, b in rows]
    if summary.get("scenarios"):
        lines.append("scenarios: " + ", ".join(f"{s['world'].split('/')[-1]} {s['end']}" for s in summary["scenarios"]))
    lines.append(f"generalization in {g['world']} ({g['episodes']} pairs): success {g['success']:.0%}, "
                 f"collision {g['collision']:.0%}, timeout {g['timeout']:.0%}, "
                 f"mean path {g['mean_path_length']:.2f} m")
    return "\n".join(lines)


def evaluate_policy(policy: Any, demos, out_dir: str | Path, world: Optional[str] = None, episodes: int = 100,
                    coefficients: Optional[Mapping[str, float]] = None, *, train_world: Optional[str] = None,
                    sim_config=None, label: str = "policy", seed: int = GENERALIZATION_SEED,
                    scenarios: bool = True, figures: bool = True, verbose: bool = True,
                    threads: Optional[int] = 1) -> dict:
    """Evaluate ``policy`` (obs (N, 24) -> actor-space actions (N, 2), or an Actor) against
    ``demos`` (a folder or a list of :class:`~expertnav.demos.schema.Demo`); write the files of the
    module docstring into ``out_dir`` and return the summary dict (``table4``, ``table5`` with
    ``policy`` / ``expert`` aggregates, ``scenarios``, ``generalization``, ``files``).

    ``world``: the generalization world (default :func:`default_generalization_world` of
    ``train_world``). ``coefficients``: of the expert-feature reward used for r_ep (default:
    Table 3). ``sim_config``: a SimConfig or its dict (the run's ``env.sim``; max_steps is fixed
    at 500). ``episodes``: generalization pairs. ``threads``: torch threads while evaluating
    (None: leave as is).
    """
    with _torch_threads(threads):
        return _evaluate_policy(policy, demos, out_dir, world, episodes, coefficients, train_world, sim_config,
                                label, seed, scenarios, figures, verbose)


def _evaluate_policy(policy, demos, out_dir, world, episodes, coefficients, train_world, sim_config, label, seed,
                     scenarios, figures, verbose) -> dict:
    fn = as_policy(policy)
    demos = _load_demos(demos)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, str] = {}

    t4 = table4(fn, demos)
    files["table4"] = str(_write_json(t4, out / "table4.json"))

    t5, runs = table5(fn, demos, coefficients=coefficients, sim_config=sim_config)
    files["table5"] = str(_write_json(t5, out / "table5.json"))
    traj = {}
    for i, (d, r) in enumerate(zip(demos, runs)):
        if r is not None:
            traj[f"policy_{i:04d}"] = r["path"].astype(np.float32)
            traj[f"expert_{i:04d}"] = expert_positions(d).astype(np.float32)
    np.savez_compressed(out / "trajectories.npz", **traj)
    files["trajectories"] = str(out / "trajectories.npz")

    scen = evaluate_scenarios(fn, sim_config=sim_config, coefficients=coefficients) if scenarios else []
    scen_public = [{k: v for k, v in s.items() if not k.startswith("_")} for s in scen]
    files["scenarios"] = str(_write_json(scen_public, out / "scenarios.json"))

    gen_world = world or default_generalization_world(train_world)
    gen = generalization(fn, gen_world, episodes=episodes, seed=seed, sim_config=sim_config)
    gen["train_world"] = train_world
    files["generalization"] = str(_write_json(gen, out / "generalization.json"))

    if figures:
        files["fig4"] = str(plot_fig4(t5["episodes"], runs, demos, out / "fig4_trajectories.png", label=label))
        files["fig5"] = str(plot_fig5(scen, out / "fig5_scenarios.png", label=label))

    summary = {"label": label, "out_dir": str(out), "table4": t4,
               "table5": {k: v for k, v in t5.items() if k != "episodes"},
               "scenarios": scen_public, "generalization": gen, "files": files}
    _write_json(summary, out / "summary.json")
    summary["files"]["summary"] = str(out / "summary.json")
    if verbose:
        print(format_summary(summary))
    return summary


def evaluate_run(run_dir: str | Path, demos, world: Optional[str] = None, episodes: int = 100,
                 policy: Any = None, out_dir: Optional[str | Path] = None,
                 coefficients: Optional[Mapping[str, float]] = None, **kw) -> dict:
    """Evaluate a run folder's policy (``RUN_DIR/checkpoints/latest.pt``) into ``RUN_DIR/eval/``.

    ``policy``: evaluate this callable instead of the checkpoint's actor (the run's config still
    gives the simulator settings, the training world and the coefficients when it has them).
    ``coefficients``: the expert-feature coefficients for r_ep; default the checkpoint's, else
    Table 3. Pass the same ones to every method of a comparison (a baseline's checkpoint has none).
    Other keywords go to :func:`evaluate_policy`.
    """
    run_dir = Path(run_dir)
    meta: dict = {}
    if policy is None:
        policy, meta = load_policy(run_dir)
    else:
        try:
            from expertnav.checkpoint import load_checkpoint

            ck = load_checkpoint(run_dir)
            meta = {"config": ck.get("config"), "coefficients": ck.get("coefficients")}
        except (FileNotFoundError, ValueError):
            meta = {}
    config = meta.get("config") or {}
    if not config and (run_dir / "config.yaml").is_file():
        import yaml

        config = yaml.safe_load((run_dir / "config.yaml").read_text()) or {}
    env = config.get("env") or {}
    kw.setdefault("train_world", env.get("world"))
    kw.setdefault("sim_config", env.get("sim"))
    kw.setdefault("label", run_dir.name)
    summary = evaluate_policy(policy, demos, out_dir or run_dir / "eval", world=world, episodes=episodes,
                              coefficients=coefficients if coefficients is not None else meta.get("coefficients"), **kw)
    summary["checkpoint"] = {k: meta.get(k) for k in ("path", "step", "updates") if k in meta}
    if "summary" in summary["files"]:
        _write_json(summary, Path(summary["files"]["summary"]))
    return summary
