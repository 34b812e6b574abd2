"""The main job (`make run`, `expertnav run`): the paper's pipeline on the bundled defaults.

scripted demos in expert_hall -> fit the coefficients -> train "ours w/ buffer" in
training_arena -> evaluate against the demonstrations and on scenarios/ -> OUT/report.md
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from expertnav.core.config import to_dict

from expertnav.method.config import load_config
from expertnav.experiments.reproduce import CONFIG_DIR, ensure_demos, run_one

MAIN_CONFIG = CONFIG_DIR / "make_run.yaml"


def main_job(out: str | Path = "runs/main", quick: bool = False, seed: int = 0) -> Path:
    """Run the whole pipeline into ``out`` and return the report's path. Re-running resumes."""
    from expertnav.core.controllers import go_to_goal
    from expertnav.experiments.report import write_main_report
    from expertnav.core.rollout import rollout_pairs

    out = Path(out)
    t0 = time.time()
    demos = ensure_demos(out / "demos", 24 if quick else 160, seed=seed)
    over = {"train": {"seed": seed}}
    if quick:
        over["train"].update(steps=3000, warmup_steps=500, eval_every=1500, eval_episodes=20, log_every=500,
                             checkpoint_every=1000)
    cfg = load_config(MAIN_CONFIG, over)
    cfg.reward.coefficients = str(demos / "coefficients.yaml")
    cfg.buffer.demos = str(demos)
    run = out / "ours_w_buffer"
    what = "already trained" if (run / "done.json").exists() else "training"
    print(f"expertnav run: {what} '{run}' for {cfg.train.steps} env steps "
          f"({cfg.env.num_envs} envs, TD3, expert reward, H {cfg.buffer.h_batch} + E {cfg.buffer.e_batch})")
    run_one(to_dict(cfg), str(run), str(demos), progress=True)
    base = rollout_pairs(go_to_goal, cfg.env.world, episodes=cfg.train.eval_episodes, seed=cfg.train.eval_seed,
                         goal_distance=(1.5, 6.0), sim_config=cfg.env.sim)
    base.pop("end")
    (out / "go_to_goal.json").write_text(json.dumps(base, indent=2))
    report = write_main_report(out, run, demos, base, wall=time.time() - t0)
    print(f"expertnav run: done in {time.time() - t0:.0f} s; report: {report}")
    return report
