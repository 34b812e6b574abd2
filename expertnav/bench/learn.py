"""`expertnav bench learn`: success on the fixed pairs against training wall-clock time, ours
against Stable-Baselines3's TD3.

Two learners, each seed of each trained in turn in this one process (nothing else of the bench
runs beside it), on the same env (``training_arena``, 16 envs), the same reward (the expert-feature
reward of eq 18 with the coefficients fitted to this bench's demonstrations) and the same fixed
evaluation pairs (seed ``train.eval_seed``, 1.5-6 m):

- ``ours``: the main job's training (``expertnav/configs/make_run.yaml``: TD3 on the paper's
  networks, batch 40 from H + 2 from E, the shared recipe), its demonstrations and coefficients
  made as the main job makes them (:func:`expertnav.experiments.reproduce.ensure_demos`);
- ``sb3``: the SB3 TD3 peer (:func:`expertnav.experiments.sb3_peer.sb3_td3`: SB3's defaults, our
  16 envs and 4 updates per vector step) on the same reward.

Each run trains for ``minutes`` of its **training clock**: wall time with the evaluations taken
out (checkpoint writes, warm-up and env steps stay in), and is evaluated every ``eval_every`` env
steps and at its end. The report gives, per learner and seed, the success curve and the training
minutes to the first evaluation at 80% and at 90% success (None when it never got there within
the budget: a seed is reported, never dropped), and the ratio of SB3's time to ours.

``OUT/demos/``                 demonstrations and coefficients
``OUT/runs/ours/seed_S/``      our run folder (`expertnav train`'s) and ``curve.json`` when done
``OUT/runs/sb3/seed_S/``       SB3's model, CSV log and ``curve.json`` when done
``OUT/learn.json``, ``OUT/learn.png``   the report and success against minutes and updates

``resume``: runs with a ``curve.json`` are kept; our interrupted run continues from its last
checkpoint (``train.checkpoint_every``), an interrupted SB3 run starts again (SB3 saves no resume
state here: its replay buffer alone is 200 MB).
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path
from typing import Callable, NamedTuple, Optional

import numpy as np

LEARNERS = ("ours", "sb3")
THRESHOLDS = (0.8, 0.9)  #: success rates whose time-to the report gives
NO_STEP_LIMIT = 10**12  #: ours' train.steps: the training clock ends the run


class LearnBudget(NamedTuple):
    """What each run of the bench gets."""

    minutes: float = 15.0
    """Training clock per run (learner x seed), min; evaluations are not counted."""
    eval_every: int = 8000
    """Env steps between evaluations (both learners; each run also ends with one)."""
    eval_episodes: int = 100
    """Fixed start/goal pairs per evaluation."""
    demos: int = 160
    """Scripted demonstrations (the main job's count) for E and the coefficients."""


# ------------------------------------------------------------------ the report's numbers
def time_to(curve: list[dict], level: float) -> Optional[float]:
    """Training minutes at the first evaluation of ``curve`` with success >= ``level``; None if none."""
    for point in curve:
        if point["success"] >= level:
            return point["minutes"]
    return None


def ratio(sb3: Optional[float], ours: Optional[float], budget: float) -> dict:
    """SB3's time over ours: ``{"ratio": r, "at_least": None}`` when both got there;
    ``{"ratio": None, "at_least": budget / ours}`` when only ours did; both None otherwise."""
    if ours is None or ours <= 0:
        return {"ratio": None, "at_least": None}
    if sb3 is None:
        return {"ratio": None, "at_least": round(budget / ours, 3)}
    return {"ratio": round(sb3 / ours, 3), "at_least": None}


def summarise(curve: list[dict], budget: LearnBudget) -> dict:
    """One run's entry: its curve, time to each of :data:`THRESHOLDS` and its last evaluation."""
    last = curve[-1]
    return {"curve": curve, "time_to": {str(t): time_to(curve, t) for t in THRESHOLDS},
            "reached": {str(t): time_to(curve, t) is not None for t in THRESHOLDS},
            "final_success": last["success"], "best_success": max(p["success"] for p in curve),
            "train_minutes": last["minutes"], "steps": last["step"], "updates": last["updates"]}


def report(runs: dict[str, list[dict]], budget: LearnBudget, seeds: int) -> dict:
    """The bench's JSON: per learner a list of :func:`summarise` entries (seed order) and per
    threshold the ratio of SB3's time to ours per seed and of the mean times (None unless every
    seed of both got there)."""
    out: dict = {"budget_minutes": budget.minutes, "eval_every": budget.eval_every,
                 "eval_episodes": budget.eval_episodes, "seeds": seeds, "thresholds": list(THRESHOLDS),
                 "clock": "training wall-clock per run, evaluation time excluded (checkpoint writes included)",
                 "learners": runs, "ratio_sb3_to_ours": {}}
    for t in map(str, THRESHOLDS):
        ours = [r["time_to"][t] for r in runs["ours"]]
        sb3 = [r["time_to"][t] for r in runs["sb3"]]
        whole = all(x is not None for x in ours + sb3)
        out["ratio_sb3_to_ours"][t] = {
            "per_seed": [ratio(s, o, budget.minutes) for s, o in zip(sb3, ours)],
            "of_means": round(float(np.mean(sb3)) / float(np.mean(ours)), 3) if whole else None}
    return out


def format_report(res: dict) -> str:
    """A few lines for the terminal: each learner's times to 80% / 90% per seed and the ratios."""
    fmt = lambda m: "never" if m is None else f"{m:.1f} min"  # noqa: E731
    lines = [f"bench learn: {res['seeds']} seed(s), {res['budget_minutes']:g} training min per run "
             f"(evaluations excluded)"]
    for name in LEARNERS:
        for s, r in enumerate(res["learners"][name]):
            times = ", ".join(f"{float(t):.0%} {fmt(r['time_to'][t])}" for t in r["time_to"])
            lines.append(f"  {name} seed {s}: {times}; final success {r['final_success']:.0%} after "
                         f"{r['steps']} steps, {r['updates']} updates")
    for t, rt in res["ratio_sb3_to_ours"].items():
        per = ", ".join("-" if x["ratio"] is None and x["at_least"] is None else
                        (f">{x['at_least']:.2f}" if x["ratio"] is None else f"{x['ratio']:.2f}") for x in rt["per_seed"])
        lines.append(f"  SB3 time / ours to {float(t):.0%}: per seed {per}; of the means "
                     f"{'-' if rt['of_means'] is None else rt['of_means']}")
    return "\n".join(lines)


def plot(res: dict, path: Path) -> Path:
    """Success against training minutes (left) and updates (right), one line per learner and seed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    colours = {"ours": "tab:blue", "sb3": "tab:orange"}
    for name in LEARNERS:
        for s, r in enumerate(res["learners"][name]):
            c = r["curve"]
            for ax, key in zip(axes, ("minutes", "updates")):
                ax.plot([p[key] for p in c], [p["success"] for p in c], marker=".", color=colours[name],
                        alpha=0.5 + 0.5 / (s + 1), label=f"{name} seed {s}")
    for ax, label in zip(axes, ("training minutes (evaluations excluded)", "updates")):
        for t in THRESHOLDS:
            ax.axhline(t, color="grey", lw=0.8, ls="--")
        ax.set_xlabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(f"success on {res['eval_episodes']} fixed pairs")
    axes[0].set_ylim(-0.02, 1.02)
    axes[1].legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ------------------------------------------------------------------ the runs
def _write_json(path: Path, obj: dict) -> None:
    from expertnav.core.fileio import atomic_write

    atomic_write(path, lambda f: f.write(json.dumps(obj, indent=2)))


def _point(step: int, updates: int, train_s: float, success: float) -> dict:
    return {"minutes": round(train_s / 60.0, 4), "step": int(step), "updates": int(updates),
            "success": float(success)}


def _bar(desc: str, budget: LearnBudget, progress: bool):
    from tqdm import tqdm

    return tqdm(total=round(budget.minutes * 60.0, 1), desc=desc, unit="s", disable=not progress,
                dynamic_ncols=True, bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} training s {postfix}")


def _advance(bar, train_s: float, success: float) -> None:
    bar.update(max(0.0, min(train_s, bar.total) - bar.n))
    bar.set_postfix_str(f"success {success:.0%}")


def train_ours(run: Path, demos: Path, seed: int, budget: LearnBudget, resume: bool, progress: bool,
               desc: str = "ours") -> list[dict]:
    """Our run of ``seed`` (make_run.yaml) into ``run`` for ``budget.minutes`` of training clock;
    returns its curve read from the run's ``metrics.jsonl`` eval records."""
    from expertnav.experiments.pipeline import MAIN_CONFIG
    from expertnav.method.config import load_config
    from expertnav.method.training import train

    cfg = load_config(MAIN_CONFIG, {"train": {"seed": seed, "steps": NO_STEP_LIMIT, "eval_every": budget.eval_every,
                                              "eval_episodes": budget.eval_episodes}})
    cfg.reward.coefficients = str(demos / "coefficients.yaml")
    cfg.buffer.demos = str(demos)
    if not (run / "done.json").exists():
        bar = _bar(desc, budget, progress)
        try:
            train(cfg, run, resume=resume, progress=False, max_train_s=budget.minutes * 60.0,
                  on_eval=lambda rec: _advance(bar, rec["train_wall"], rec["success"]))
        finally:
            bar.close()
    records = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines() if line.strip()]
    return [_point(r["step"], r["updates"], r["train_wall"], r["success"]) for r in records if r["kind"] == "eval"]


def train_sb3(run: Path, demos: Path, seed: int, budget: LearnBudget, progress: bool,
              desc: str = "sb3") -> list[dict]:
    """SB3's TD3 of ``seed`` into ``run`` (started afresh) for ``budget.minutes`` of training
    clock, on our reward and evaluation pairs; returns its curve."""
    from stable_baselines3.common.callbacks import BaseCallback

    from expertnav.core.rollout import rollout_pairs
    from expertnav.experiments.pipeline import MAIN_CONFIG
    from expertnav.experiments.sb3_peer import sb3_td3
    from expertnav.method.config import load_config
    from expertnav.method.rewards import reward_from_config

    cfg = load_config(MAIN_CONFIG)
    cfg.reward.coefficients = str(demos / "coefficients.yaml")
    if run.exists():
        shutil.rmtree(run)  # an interrupted SB3 run of this bench: it has no resume state
    run.mkdir(parents=True)
    model = sb3_td3(run, reward_from_config(cfg.reward), seed=seed, num_envs=cfg.env.num_envs,
                    updates_per_step=cfg.train.updates_per_step, world=cfg.env.world)
    tc = cfg.train
    policy: Callable = lambda obs: model.predict(obs, deterministic=True)[0]  # noqa: E731
    curve: list[dict] = []
    bar = _bar(desc, budget, progress)

    class Clock(BaseCallback):
        """Evaluates every ``eval_every`` env steps off the clock; stops at the budget."""

        def _on_training_start(self) -> None:
            self.t0, self.eval_s, self.last = time.time(), 0.0, 0

        def train_s(self) -> float:
            return time.time() - self.t0 - self.eval_s

        def evaluate(self) -> None:
            t, step = time.time(), self.num_timesteps
            point = _point(step, model._n_updates, self.train_s(), 0.0)
            res = rollout_pairs(policy, cfg.env.world, episodes=budget.eval_episodes, seed=tc.eval_seed,
                                goal_distance=(1.5, 6.0), sim_config=cfg.env.sim)
            point["success"] = float(res["success"])
            curve.append(point)
            _advance(bar, point["minutes"] * 60.0, point["success"])
            self.eval_s += time.time() - t
            self.last = step

        def _on_step(self) -> bool:
            if self.num_timesteps // budget.eval_every != self.last // budget.eval_every:
                self.evaluate()
            return self.train_s() < budget.minutes * 60.0

    clock = Clock()
    try:
        model.learn(total_timesteps=NO_STEP_LIMIT, callback=clock)
        if clock.last != clock.num_timesteps or not curve:
            clock.evaluate()
    finally:
        bar.close()
    model.save(run / "sb3_td3")
    return curve


def run_learn_bench(out: str | Path, seeds: int = 3, budget: LearnBudget = LearnBudget(), resume: bool = False,
                    progress: bool = True) -> dict:
    """Train ours and SB3 for each of ``seeds`` seeds in turn (ours first, then SB3, seed by seed),
    write ``OUT/learn.json`` and ``OUT/learn.png`` and return the report (:func:`report`).

    Without ``resume`` an ``OUT`` that holds runs is refused (ValueError); with it, finished runs
    are kept and an interrupted one continues (see the module's docstring)."""
    from expertnav.experiments.reproduce import ensure_demos

    if seeds < 1 or not budget.minutes > 0 or budget.eval_every < 1 or budget.eval_episodes < 1 or budget.demos < 1:
        raise ValueError(f"bench learn needs seeds >= 1 and a positive budget, got seeds {seeds}, {budget}")
    out = Path(out)
    if (out / "runs").exists() and not resume:
        raise ValueError(f"{out} already holds bench learn runs; pass --resume to continue them or choose another --out")
    demos = ensure_demos(out / "demos", budget.demos, seed=0)
    load = [round(x, 2) for x in os.getloadavg()]  # the clock is wall time: a loaded machine stretches it
    runs: dict[str, list[dict]] = {name: [] for name in LEARNERS}
    total = seeds * len(LEARNERS)
    for s in range(seeds):
        for name in LEARNERS:
            run = out / "runs" / name / f"seed_{s}"
            done = run / "curve.json"
            desc = f"{name} seed {s} ({s * len(LEARNERS) + LEARNERS.index(name) + 1}/{total})"
            if done.exists():
                kept = json.loads(done.read_text())
                if kept["budget"] != budget._asdict():  # never report runs of two budgets as one
                    raise ValueError(f"{done} was trained with {kept['budget']}, this call asks for "
                                     f"{budget._asdict()}; use the same options or another --out")
                curve = kept["curve"]
            else:
                curve = (train_ours(run, demos, s, budget, resume, progress, desc) if name == "ours"
                         else train_sb3(run, demos, s, budget, progress, desc))
                _write_json(done, {"learner": name, "seed": s, "budget": budget._asdict(), "curve": curve})
            runs[name].append(summarise(curve, budget))
    res = report(runs, budget, seeds)
    res["load_average"] = {"start": load, "end": [round(x, 2) for x in os.getloadavg()]}  # 1, 5, 15 min
    res["files"] = {"json": str(out / "learn.json"), "png": str(out / "learn.png"), "runs": str(out / "runs")}
    plot(res, out / "learn.png")
    _write_json(out / "learn.json", res)
    return res
