"""The main job (`make run`, `expertnav run`): the paper's pipeline on the bundled defaults.

scripted demos in expert_hall -> fit the coefficients -> train "ours w/ buffer" in
training_arena -> evaluate against the demonstrations and on scenarios/ -> long routes and the
cleaning of expert_hall by the policy beside pure pursuit -> OUT/report.md
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from expertnav.core.config import to_dict

from expertnav.method.config import load_config
from expertnav.experiments.reproduce import CONFIG_DIR, ensure_demos, run_one

MAIN_CONFIG = CONFIG_DIR / "make_run.yaml"
NAV_WORLD = "expert_hall"  #: the world of the main job's cleaning and first long routes
#: the main job's long routes: expert_hall, a generated floor and a map_server map, both held out from
#: training (floor seeds from core.buildings.EVAL_FLOOR_SEED0 up), each into OUT/<folder>/
ROUTE_WORLDS = (("routes", NAV_WORLD), ("routes_building", "building"), ("routes_site_map", "site_map"))
ROUTE_BUILDING_SEED = 1_000_001_001  #: the generated floor of the routes (a held-out seed)
NAV_ROUTES = 50  #: long routes in the main job (6 with --quick)
QUICK_CLEAN_STEPS = 1500  #: the --quick job's cleaning stops after this many steps (150 s)


def _route_world(name: str):
    from expertnav.core.worlds import generate_building

    return generate_building(ROUTE_BUILDING_SEED) if name == "building" else name


def routes_and_cleaning(out: Path, run: Path, quick: bool = False) -> dict:
    """Long routes (:data:`ROUTE_WORLDS`) by the run's policy with the planner, the bare policy and
    pure pursuit (``OUT/routes/``, ``OUT/routes_building/``, ``OUT/routes_site_map/``), and the
    cleaning of expert_hall by the policy and by pure pursuit (``OUT/clean/``,
    ``OUT/clean_pure_pursuit/``: coverage.json and coverage.png each). Returns what the report
    shows (``routes``: one result per world), with ``wall_s``."""
    from expertnav.experiments.cleaning import (CLEAN_EDGE_CLEARANCE, clean, cleaning_controller, default_start,
                                                format_clean, plot_coverage, public)
    from expertnav.experiments.evaluate.common import _torch_threads, _write_json
    from expertnav.experiments.routes import evaluate_routes, load_route_policy, sim_settings, world_planner

    t0 = time.time()
    policy, sim = load_route_policy(run)
    sim_cfg = sim_settings(sim)
    with _torch_threads(1):
        routes = [evaluate_routes(policy, _route_world(world), n=6 if quick else NAV_ROUTES, sim_config=sim_cfg,
                                  out_dir=out / folder) for folder, world in ROUTE_WORLDS]
        world, planner = world_planner(NAV_WORLD)
        start = default_start(world, planner)
        cleaning = {}
        for key, kind in (("clean", "policy"), ("clean_pure_pursuit", "pure-pursuit")):
            res = clean(cleaning_controller(kind, policy), world, start=start, planner=planner,
                        edge_clearance=CLEAN_EDGE_CLEARANCE[kind], sim_config=sim_cfg, progress=True,
                        max_steps=QUICK_CLEAN_STEPS if quick else None)
            folder = out / key
            folder.mkdir(parents=True, exist_ok=True)
            png = plot_coverage(world, res, folder / "coverage.png")
            pub = {**public(res), "files": {"coverage": str(folder / "coverage.json"), "map": str(png)}}
            _write_json(pub, folder / "coverage.json")
            print(f"expertnav run: {format_clean(pub)}")
            cleaning[key] = pub
    return {"routes": routes, "cleaning": cleaning, "wall_s": time.time() - t0}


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
    nav = routes_and_cleaning(out, run, quick=quick)
    report = write_main_report(out, run, demos, base, wall=time.time() - t0, nav=nav)
    print(f"expertnav run: done in {time.time() - t0:.0f} s; report: {report}")
    return report
