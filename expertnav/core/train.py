"""The training loop (sections 4-5): batched experience, mixed H/E batches, TD3 or DDPG updates.

A run folder holds::

    RUN_DIR/config.yaml              the resolved configuration
    RUN_DIR/metrics.jsonl            one record per ``log_every`` env steps (and per evaluation);
                                     "train" records count episodes (success, collision, timeout),
                                     "eval" records give rates (fractions of the pairs)
    RUN_DIR/tb/                      TensorBoard events: q/mean, q/max of every update (x: updates);
                                     train/{success,collision,timeout}_rate, train/episode_return,
                                     train/critic_loss, train/actor_loss, train/sigma per log window
                                     and eval/*_rate, eval/val_success per evaluation (x: env steps)
    RUN_DIR/checkpoints/latest.pt    the policy (actor, config, method metadata) for export/evaluate:
                                     while training the current actor; at the end the best-validated
                                     one (``train.select_best``; ties keep the earlier)
    RUN_DIR/checkpoints/last.pt      the last actor, written at the end
    RUN_DIR/checkpoints/state.pt     everything needed to resume exactly (agent, optimizers,
                                     buffers, simulator, exploration schedule, RNG states)
    RUN_DIR/done.json                written when the run finished its budget

Checkpoints are atomic (temp file + rename): a kill at any moment leaves the last good one, and
``--resume`` continues from it bit for bit.

The loop knows no method: what a method adds comes in as :class:`Plugins` (the reward function, an
extra batch source mixed into every batch, metadata for the policy checkpoints);
:mod:`expertnav.method.training` plugs in the paper's.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from collections import deque
from pathlib import Path
from typing import Callable, Optional, Union

import numpy as np
import torch
import yaml

from expertnav.core.agents import make_agent
from expertnav.core.checkpoint import atomic_torch_save, save_policy_checkpoint, torch_load
from expertnav.core.config import AgentConfig, ConfigError, to_dict
from expertnav.core.controllers import go_to_goal
from expertnav.core.env import sparse_reward
from expertnav.core.env.mixed import make_vector_env
from expertnav.core.env.nav_env import RewardFn
from expertnav.core.env.vector import real_next_obs
from expertnav.core.nstep import NStepAccumulator
from expertnav.core.replay import FixedBuffer, MixedSampler, ReplayBuffer
from expertnav.core.rollout import rollout_pairs
from expertnav.core.rundir import changed_keys, run_files, run_lock, stored_config, trim_logs


@dataclasses.dataclass
class Plugins:
    """What a method plugs into the training loop."""

    reward_fn: RewardFn = sparse_reward
    """The reward of every env step (``RewardFn``: obs, vw, next_obs, goal, collision -> (B,))."""
    extra: Optional[FixedBuffer] = None
    """A fixed batch source mixed into every batch (the method's expert buffer E), or None."""
    extra_batch: int = 0
    """Samples per update from ``extra`` (0: every batch from H alone)."""
    extra_batch_start: Optional[int] = None
    """Samples from ``extra`` in the first batch, annealed linearly to ``extra_batch`` over
    ``extra_anneal`` updates at a constant batch size (:class:`MixedSampler`); None: no annealing."""
    extra_anneal: int = 0
    """Updates over which the share of ``extra`` anneals from ``extra_batch_start``."""
    metadata: Optional[dict] = None
    """Stored with every policy checkpoint under ``"method"`` (e.g. the reward's coefficients)."""


PluginsLike = Union[Plugins, Callable[..., Plugins], None]


def capped_threads(agent: AgentConfig, max_threads: Optional[int]) -> AgentConfig:
    """``agent`` with ``parallel_threads`` at most ``max_threads`` (the CPUs a run was given; None:
    no cap). The count does not change the results, so a run's stored config keeps the one asked for."""
    if max_threads is None or agent.parallel_threads <= max_threads:
        return agent
    return dataclasses.replace(agent, parallel_threads=max(1, int(max_threads)))


class Trainer:
    """Owns one run: env, agent, buffers, schedules, logging and checkpoints. ``cfg`` has the
    sections ``env``, ``agent``, ``buffer`` (an :class:`expertnav.core.config.ReplayConfig`) and
    ``train`` (:class:`expertnav.core.config.Config`, or a method's config with more sections);
    ``plugins`` is a :class:`Plugins` or a function of ``cfg`` returning one. ``max_threads`` caps
    ``agent.parallel_threads`` for this process only (see :func:`capped_threads`)."""

    def __init__(self, cfg, out: str | Path, plugins: PluginsLike = None, progress: bool = True,
                 max_threads: Optional[int] = None):
        self.cfg = cfg
        self.out = Path(out)
        self.progress = progress
        tc = cfg.train
        torch.set_num_threads(max(1, tc.threads))
        torch.set_flush_denormal(True)
        torch.manual_seed(tc.seed)
        self.plugins = plugins(cfg) if callable(plugins) else (plugins or Plugins())
        self.reward_fn = self.plugins.reward_fn
        # one NavVectorEnv, or with env.worlds a MixedVectorEnv of one per world (the same interface)
        self.env = make_vector_env(cfg.env, reward_fn=self.reward_fn)
        self.final_goal_distance = tuple(self.env.goal_distance)
        self.agent = make_agent(capped_threads(cfg.agent, max_threads), seed=tc.seed)
        self.H = ReplayBuffer(cfg.buffer.capacity)
        self.nstep = NStepAccumulator(cfg.env.num_envs, cfg.buffer.n_step, cfg.agent.discount)
        self.sampler = MixedSampler(self.H, self.plugins.extra, cfg.buffer.h_batch, self.plugins.extra_batch,
                                    rng=np.random.default_rng(tc.seed + 7),
                                    e_batch_start=self.plugins.extra_batch_start, anneal=self.plugins.extra_anneal)
        self.rng = np.random.default_rng(tc.seed + 3)  # exploration noise and warm-up actions
        self.step = 0  # env steps (summed over the batch)
        self.updates_due = 0.0
        self.episodes = 0
        self.ep_return = np.zeros(cfg.env.num_envs)
        self.recent = deque(maxlen=100)  # (end code, return) of the last episodes
        self._lines = False  # progress as plain lines (set by run() when stderr is not a TTY)
        self.window = self._new_window()
        self.wall_offset = 0.0  # wall time of the processes that trained this run before a resume
        self.eval_wall = 0.0  # of the wall time, the seconds spent in evaluate()
        self.on_eval: Optional[Callable[[dict], None]] = None  # called with every evaluation record
        self.best: Optional[dict] = None  # {"success", "step", "actor"}: best on the validation pairs
        self.last_eval: Optional[dict] = None  # the evaluation at the checkpoint's step, if logged
        self.obs = None

    # ------------------------------------------------------------------ schedules
    def sigma(self) -> float:
        """Gaussian exploration std (actor space), linear decay."""
        tc = self.cfg.train
        f = min(1.0, self.step / max(1, tc.expl_noise_decay_steps))
        return tc.expl_noise_start + f * (tc.expl_noise_end - tc.expl_noise_start)

    def goal_distance(self) -> tuple[float, float]:
        tc = self.cfg.train
        if tc.curriculum_steps <= 0:
            return self.final_goal_distance
        f = min(1.0, self.step / tc.curriculum_steps)
        lo0, hi0 = tc.curriculum_start
        lo1, hi1 = self.final_goal_distance
        return (lo0 + f * (lo1 - lo0), hi0 + f * (hi1 - hi0))

    # ------------------------------------------------------------------ logging
    @staticmethod
    def _new_window() -> dict:
        return {"goal": 0, "collision": 0, "timeout": 0, "returns": [], "critic_loss": [], "actor_loss": [],
                "q_mean": [], "q_max": [], "updates": 0}

    def _open_logs(self):
        from torch.utils.tensorboard import SummaryWriter

        # no purge_step: the tags count env steps (train/, eval/) or updates (q/), so one purge step
        # cannot fit both; load() has trimmed the events of a resumed run instead (trim_logs)
        self.tb = SummaryWriter(str(self.out / "tb"))
        self.metrics = open(self.out / "metrics.jsonl", "a")

    def _record(self, rec: dict) -> None:
        self.metrics.write(json.dumps(rec) + "\n")
        self.metrics.flush()

    def wall(self) -> float:
        """Seconds this run has trained for, over all its processes (evaluations included)."""
        return self.wall_offset + time.time() - self.t0

    def train_wall(self) -> float:
        """:meth:`wall` less the time spent evaluating: the training clock, s."""
        return self.wall() - self.eval_wall

    def _log_window(self) -> None:
        w = self.window
        n_ep = w["goal"] + w["collision"] + w["timeout"]
        mean = lambda xs: float(np.mean(xs)) if xs else None  # noqa: E731
        rec = {"kind": "train", "step": self.step, "updates": self.agent.updates, "wall": round(self.wall(), 3),
               "episodes": n_ep, "success": w["goal"], "collision": w["collision"], "timeout": w["timeout"],
               "episode_return": mean(w["returns"]), "critic_loss": mean(w["critic_loss"]),
               "actor_loss": mean(w["actor_loss"]), "q_mean": mean(w["q_mean"]),
               "q_max": float(np.max(w["q_max"])) if w["q_max"] else None, "sigma": round(self.sigma(), 4),
               "goal_distance": list(self.goal_distance())}
        self._record(rec)
        if n_ep:
            for k in ("success", "collision", "timeout"):
                self.tb.add_scalar(f"train/{k}_rate", rec[k] / n_ep, self.step)
            self.tb.add_scalar("train/episode_return", rec["episode_return"], self.step)
        for k in ("critic_loss", "actor_loss"):  # window means, against env steps like the rates
            if rec[k] is not None:
                self.tb.add_scalar(f"train/{k}", rec[k], self.step)
        self.tb.add_scalar("train/sigma", rec["sigma"], self.step)
        self.window = self._new_window()
        if self._lines:
            t, s0, u0 = self._line_t
            dt = max(time.time() - t, 1e-9)
            sr = f"{np.mean([c == 1 for c in self.recent]):.0%}" if self.recent else "-"
            print(f"step {self.step}/{self._total}: {(self.step - s0) / dt:.0f} steps/s, "
                  f"{(self.agent.updates - u0) / dt:.0f} updates/s, recent success {sr}, sigma {rec['sigma']:.2f}",
                  file=sys.stderr, flush=True)
            self._line_t = (time.time(), self.step, self.agent.updates)

    def _rollout(self, policy, seed: int) -> dict:
        """``policy`` on ``eval_episodes`` fixed pairs of ``env.world`` (with ``env.worlds``, the mix's
        world named there: the periodic evaluation runs in one world, not the mix)."""
        tc = self.cfg.train
        res = rollout_pairs(policy, self.cfg.env.world, episodes=tc.eval_episodes, seed=seed,
                            goal_distance=self.final_goal_distance, sim_config=self.cfg.env.sim)
        return {k: res[k] for k in ("success", "collision", "timeout", "mean_steps", "mean_path_length")}

    def evaluate(self) -> dict:
        """The deterministic actor on the fixed evaluation pairs (the learning curve); with
        ``select_best``, also on the validation pairs, keeping the best actor."""
        tc = self.cfg.train
        t0 = time.time()
        rec = {"kind": "eval", "step": self.step, "updates": self.agent.updates, "wall": round(self.wall(), 3),
               "train_wall": round(self.train_wall(), 3), **self._rollout(self.agent.act, tc.eval_seed)}
        if tc.select_best:
            val = self._rollout(self.agent.act, tc.val_seed)
            rec["val_success"] = val["success"]
            if self.best is None or val["success"] > self.best["success"]:
                actor = {k: v.detach().clone() for k, v in self.agent.actor.state_dict().items()}
                self.best = {"success": val["success"], "step": self.step, "actor": actor, "eval": dict(rec)}
        self._record(rec)
        for k in ("success", "collision", "timeout"):
            self.tb.add_scalar(f"eval/{k}_rate", rec[k], self.step)
        if "val_success" in rec:
            self.tb.add_scalar("eval/val_success", rec["val_success"], self.step)
        self.eval_wall += time.time() - t0
        if self.on_eval is not None:
            self.on_eval(rec)
        return rec

    def _finish_selection(self, last_eval: dict) -> dict:
        """Make the best validated actor the run's policy; returns its evaluation record."""
        ck = self.out / "checkpoints"
        save_policy_checkpoint(ck / "last.pt", self.agent.actor, to_dict(self.cfg), self.plugins.metadata,
                               step=self.step, updates=self.agent.updates)
        if self.best is None or self.best["step"] == self.step:
            return last_eval
        from expertnav.core.agents import make_actor

        actor = make_actor(self.cfg.agent)
        actor.load_state_dict(self.best["actor"])
        save_policy_checkpoint(ck / "latest.pt", actor, to_dict(self.cfg), self.plugins.metadata,
                               step=self.best["step"], selected="best validation success",
                               val_success=self.best["success"])
        return {**self.best["eval"], "selected": True}

    # ------------------------------------------------------------------ checkpoints
    def save(self) -> None:
        ck = self.out / "checkpoints"
        state = {"agent": self.agent.state_dict(), "H": self.H.state_dict(), "sampler_rng": self.sampler.rng,
                 "sampler_drawn": self.sampler.drawn,
                 "rng": self.rng, "sim": self.env.state_dict(), "obs": self.obs, "step": self.step,
                 "nstep": self.nstep.state_dict(),
                 "updates_due": self.updates_due, "episodes": self.episodes, "ep_return": self.ep_return,
                 "recent": list(self.recent), "window": self.window, "wall": self.wall(), "eval_wall": self.eval_wall, "best": self.best,
                 "torch_rng": torch.get_rng_state(), "config": to_dict(self.cfg)}
        atomic_torch_save(state, ck / "state.pt")
        save_policy_checkpoint(ck / "latest.pt", self.agent.actor, to_dict(self.cfg), self.plugins.metadata,
                               step=self.step, updates=self.agent.updates)

    def load(self) -> bool:
        """Restore ``checkpoints/state.pt`` if there is one (False if not) and drop the log records
        written after it (the resumed run writes them again, bit for bit)."""
        path = self.out / "checkpoints" / "state.pt"
        if not path.exists():
            return False
        # onto the CPU: torch.set_rng_state takes a CPU tensor, and the agent's and optimizers'
        # load_state_dict copy their tensors onto the agent's device
        st = torch_load(path, weights_only=False)
        if not isinstance(st, dict) or not {"agent", "config", "step"} <= set(st):
            raise ValueError(f"{path}: not a resume state written by expertnav train")
        differ = changed_keys(st["config"], to_dict(self.cfg))
        if differ:
            raise ConfigError(f"{self.out}: --resume with a configuration that differs from the run's checkpoint "
                              f"in {differ}; start a new RUN_DIR or use the same config")
        self.agent.load_state_dict(st["agent"])
        self.H.load_state_dict(st["H"])
        self.sampler.rng, self.rng = st["sampler_rng"], st["rng"]
        self.sampler.drawn = int(st.get("sampler_drawn", self.agent.updates))  # one batch per update
        self.env.load_state_dict(st["sim"])  # the env's own state_dict(); it counts as reset
        if "nstep" in st:
            self.nstep.load_state_dict(st["nstep"])
        self.obs, self.step, self.updates_due = st["obs"], st["step"], st["updates_due"]
        self.episodes, self.ep_return = st["episodes"], st["ep_return"]
        self.recent = deque(st["recent"], maxlen=100)
        self.window, self.wall_offset = st["window"], st["wall"]
        self.eval_wall = st.get("eval_wall", 0.0)  # states written before the training clock: none
        self.best = st.get("best")
        torch.set_rng_state(st["torch_rng"])
        self.last_eval = trim_logs(self.out, self.step, self.agent.updates)
        return True

    # ------------------------------------------------------------------ the loop
    def _act(self, obs: np.ndarray) -> np.ndarray:
        n = obs.shape[0]
        tc = self.cfg.train
        if self.step < tc.warmup_steps:
            if tc.warmup_policy == "random":
                return self.rng.uniform(-1.0, 1.0, (n, 2))
            a = go_to_goal(obs)
        else:
            a = self.agent.act(obs)
        return np.clip(a + self.rng.normal(0.0, self.sigma(), a.shape), -1.0, 1.0)

    def _update(self, k: int) -> None:
        """``k`` updates in a row (no env step between them: the buffers do not change, so the
        batches are drawn first; the agent shares work between consecutive updates)."""
        u0 = self.agent.updates
        infos = self.agent.update_many([self.sampler.sample() for _ in range(k)])
        w = self.window
        for u, info in enumerate(infos, u0 + 1):
            w["updates"] += 1
            w["critic_loss"].append(info["critic_loss"])
            if info.get("actor_loss") is not None:
                w["actor_loss"].append(info["actor_loss"])
            w["q_mean"].append(info["q_mean"])
            w["q_max"].append(info["q_max"])
            self.tb.add_scalar("q/mean", info["q_mean"], u)
            self.tb.add_scalar("q/max", info["q_max"], u)

    def run(self, total_steps: Optional[int] = None, max_train_s: Optional[float] = None) -> dict:
        """Train up to ``total_steps`` env steps (None: ``train.steps``) or, with ``max_train_s``,
        until the training clock (:meth:`train_wall`, s) reaches it, whichever comes first."""
        tc = self.cfg.train
        total = int(total_steps if total_steps is not None else tc.steps)
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "config.yaml").write_text(yaml.safe_dump(to_dict(self.cfg), sort_keys=False))
        self._open_logs()
        self.t0 = time.time()
        n = self.cfg.env.num_envs
        if self.obs is None:
            self.obs, _ = self.env.reset(seed=tc.seed * 1000)
        from tqdm import tqdm

        # a TTY gets a bar; a log file (CI, nohup) one plain line per log record instead of a
        # single line of carriage returns
        self._lines = self.progress and not sys.stderr.isatty()
        self._total, self._line_t = -(-total // n) * n, (time.time(), self.step, self.agent.updates)
        bar = tqdm(total=self._total, initial=self.step, unit="step", disable=not self.progress or self._lines,
                   dynamic_ncols=True, mininterval=1.0)
        last_eval = self.last_eval
        u0, t_bar = self.agent.updates, time.time()
        try:
            while self.step < total and (max_train_s is None or self.train_wall() < max_train_s):
                self.env.goal_distance = self.goal_distance()
                a = self._act(self.obs)
                next_obs, r, term, trunc, info = self.env.step(a)
                real_next = real_next_obs(next_obs, info)  # the finished envs' final observations
                # a truncation bootstraps: only goal and collision are terminal (done = 1)
                self.H.add(**self.nstep.push(self.obs, a, r, real_next, term, trunc))
                self.ep_return += r
                for k in np.flatnonzero(term | trunc):
                    code = int(info["final_info"]["end"][k])
                    self.window[("", "goal", "collision", "timeout")[code]] += 1
                    self.window["returns"].append(float(self.ep_return[k]))
                    self.recent.append(code)
                    self.ep_return[k] = 0.0
                    self.episodes += 1
                self.obs = next_obs
                prev = self.step
                self.step += n
                if self.step > tc.warmup_steps and len(self.H) >= self.cfg.buffer.h_batch:
                    self.updates_due += n * tc.updates_per_step
                    k = int(self.updates_due)
                    if k > 0:
                        self._update(k)
                        self.updates_due -= k
                crossed = lambda every: every > 0 and prev // every != self.step // every  # noqa: E731
                if crossed(tc.log_every):
                    self._log_window()
                if crossed(tc.eval_every):
                    last_eval = self.evaluate()
                if crossed(tc.checkpoint_every):
                    self.save()
                bar.update(n)
                if time.time() - t_bar > 2.0:
                    dt = time.time() - t_bar
                    sr = f"{np.mean([c == 1 for c in self.recent]):.0%}" if self.recent else "-"
                    bar.set_postfix({"upd/s": f"{(self.agent.updates - u0) / dt:.0f}", "success": sr,
                                     "sigma": f"{self.sigma():.2f}"}, refresh=False)
                    u0, t_bar = self.agent.updates, time.time()
        finally:
            bar.close()
        w = self.window
        if w["updates"] or w["goal"] + w["collision"] + w["timeout"]:
            self._log_window()
        if last_eval is None or last_eval["step"] != self.step:
            last_eval = self.evaluate()
        self.save()
        final = self._finish_selection(last_eval) if self.cfg.train.select_best else last_eval
        summary = {"step": self.step, "updates": self.agent.updates, "wall": self.wall(),
                   "train_wall": self.train_wall(), "final_eval": final, "last_eval": last_eval}
        (self.out / "done.json").write_text(json.dumps(summary, indent=2))
        self.tb.close()
        self.metrics.close()
        return summary


def train(cfg, out: str | Path, plugins: PluginsLike = None, resume: bool = False, progress: bool = True,
          total_steps: Optional[int] = None, max_threads: Optional[int] = None,
          max_train_s: Optional[float] = None, on_eval: Optional[Callable[[dict], None]] = None) -> dict:
    """Train one run of ``cfg`` with ``plugins`` (see :class:`Trainer`) into ``out``; with ``resume``
    continue from its last checkpoint.

    Never overwrites a run: without ``resume``, a folder that holds one is refused. With it, a
    folder holding a finished run's policy but not its resume state (``checkpoints/state.pt``) is
    refused too, a run killed before its first checkpoint starts again from step 0 (its logs are
    replaced: the same config and seed write them again), and a finished run is returned as it is
    unless ``train.steps`` (or ``total_steps``) now asks for more. ``max_threads``: the CPUs this run
    may use, a cap on ``agent.parallel_threads`` that leaves the results and the stored config as they are
    (`reproduce` gives each of its concurrent runs its share of the cores). ``max_train_s`` also ends
    the run when its training clock (wall time less evaluations, s) reaches it; ``on_eval`` is called
    with every evaluation record (`expertnav bench learn` uses both)."""
    out = Path(out)
    _refuse_a_run(out, resume)  # before run_lock creates the folder
    created = not out.exists()
    try:
        with run_lock(out):
            return _train(cfg, out, plugins, resume, progress, total_steps, max_threads, max_train_s, on_eval)
    except BaseException:
        if created and {p.name for p in out.iterdir()} <= {".lock"}:  # refused before writing anything
            (out / ".lock").unlink(missing_ok=True)
            out.rmdir()
        raise


def _refuse_a_run(out: Path, resume: bool) -> list[str]:
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"--out {out} is a file, not a run folder")
    found = run_files(out)
    if not resume and found:
        raise ConfigError(f"{out} already holds a run ({', '.join(found)}); pass --resume to continue it "
                          f"or choose another --out")
    return found


def _train(cfg, out: Path, plugins: PluginsLike, resume: bool, progress: bool, total_steps: Optional[int],
           max_threads: Optional[int] = None, max_train_s: Optional[float] = None,
           on_eval: Optional[Callable[[dict], None]] = None) -> dict:
    found = _refuse_a_run(out, resume)  # again under the lock: another process may have started one
    t = Trainer(cfg, out, plugins, progress=progress, max_threads=max_threads)
    t.on_eval = on_eval
    total = int(total_steps if total_steps is not None else cfg.train.steps)
    if resume and not t.load():
        if set(found) & {"checkpoints/latest.pt", "done.json"}:
            raise ConfigError(f"{out}: --resume needs checkpoints/state.pt, the run's resume state, which this "
                              f"folder lacks (it holds {', '.join(found)}), so the run cannot be continued "
                              f"exactly; choose another --out")
        stored = stored_config(out)
        differ = "" if stored is None else changed_keys(stored, to_dict(cfg))
        if differ:
            raise ConfigError(f"{out}: --resume of a run killed before its first checkpoint, with a "
                              f"configuration that differs in {differ}; use the same config or choose another --out")
        trim_logs(out, 0, 0)
        if progress:
            print(f"expertnav: no checkpoint in {out}; starting the run from step 0")
    elif resume and t.step >= total and (out / "done.json").is_file():
        if progress:
            print(f"expertnav: {out} already finished {t.step} env steps; pass a larger --steps to train on")
        return json.loads((out / "done.json").read_text())
    (out / "done.json").unlink(missing_ok=True)  # a continued run is unfinished until it ends
    return t.run(total_steps, max_train_s)
def format_summary(summary: dict, pairs: int) -> str:
    """The line `expertnav train` prints: the run's policy (latest.pt) is the best-validated actor,
    which may be an earlier one than the last; both are named then."""
    rates = lambda e: (f"success {e['success']:.0%}, collision {e['collision']:.0%}, "  # noqa: E731
                       f"timeout {e['timeout']:.0%}")
    ev, last = summary["final_eval"], summary.get("last_eval") or summary["final_eval"]
    head = f"trained {summary['step']} env steps, {summary['updates']} updates in {summary['wall']:.0f} s; "
    if ev.get("selected") and ev["step"] != last["step"]:
        return (head + f"the policy (checkpoints/latest.pt) is the best-validated actor, from step {ev['step']} "
                f"(validation success {ev.get('val_success', 0):.0%}; ties keep the earlier one): {rates(ev)} on "
                f"{pairs} pairs; the last actor (checkpoints/last.pt, step {last['step']}): {rates(last)}")
    return head + f"evaluation on {pairs} pairs: {rates(ev)}"
