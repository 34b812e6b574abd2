"""`expertnav` command line. It only parses arguments and calls library functions."""

from __future__ import annotations

import argparse
import json
import os
import sys


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _positive_int(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return n


#: the extra (pyproject.toml) that installs each optional top-level package a command may import
EXTRA_OF = {**dict.fromkeys(("torch", "numba", "scipy", "gymnasium", "yaml", "matplotlib", "PIL", "tqdm",
                             "tensorboard", "skimage", "sklearn"), "train"),
            "onnxruntime": "robot", "onnx": "export", "ray": "cluster", "pygame": "teleop", "rosbags": "ros",
            "irsim": "bench", "stable_baselines3": "bench", "rclpy": "ros2"}


def missing_extra(e: ImportError) -> str | None:
    """The extra that would install the package whose import raised ``e``; None if it is not one."""
    return EXTRA_OF.get((getattr(e, "name", None) or "").partition(".")[0])


# ----------------------------------------------------------------------------- handlers
def _run(a):
    from expertnav.experiments.pipeline import main_job

    main_job(out=a.out, quick=a.quick, seed=a.seed)


def _drive(a):
    from expertnav.core.env.drive import demo_drive

    print(demo_drive(world=a.world, out=a.out, steps=a.steps, seed=a.seed))


def _worlds_list(a):
    from expertnav.core.worlds import list_worlds

    print("\n".join(list_worlds()))


def _worlds_show(a):
    from expertnav.core.plotting import save_world_png

    print(save_world_png(a.name, a.out))


def _worlds_generate(a):
    from expertnav.core.worlds import generate_building, save_world

    size = a.size * 2 if len(a.size) == 1 else a.size
    if len(size) != 2:
        raise ValueError(f"--size: expected W or W,H, got {','.join(f'{v:g}' for v in a.size)}")
    world = generate_building(a.seed, size=size)
    print(save_world(world, a.out, description=f"a generated floor: `expertnav worlds generate --seed {a.seed} "
                                               f"--size {size[0]:g},{size[1]:g}`"))


def _worlds_export_map(a):
    from expertnav.core.worlds import export_map

    print(export_map(a.name, a.out, resolution=a.resolution))


def _positive_float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        x = float("nan")
    if not (x > 0 and x != float("inf")):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return x


def _bench_sim(a):
    from expertnav.bench.sim import run_sim_bench

    res = run_sim_bench(seconds=a.seconds, include_irsim=not a.no_irsim, world=a.world)
    print(json.dumps(res) if a.json else json.dumps(res, indent=2))


def _bench_train(a):
    from expertnav.bench.train import run_train_bench

    res = run_train_bench(updates=a.updates, include_sb3=not a.no_sb3)
    print(json.dumps(res) if a.json else json.dumps(res, indent=2))


def _bench_ceiling(a):
    from expertnav.bench.ceiling import run_ceiling_bench

    res = run_ceiling_bench(updates=a.updates, include_sb3=not a.no_sb3)
    print(json.dumps(res) if a.json else json.dumps(res, indent=2))


def _diagnose_stalls(a):
    from expertnav.experiments.stalls import diagnose_stalls, format_stalls, write_stalls

    rep = diagnose_stalls(a.run_dir, world=a.world, episodes=a.episodes, scenarios=not a.no_scenarios)
    print(format_stalls(rep))
    if a.out:
        print(write_stalls(rep, a.out))


def _bench_learn(a):
    from expertnav.bench.learn import LearnBudget, format_report, run_learn_bench

    budget = LearnBudget(minutes=a.minutes, eval_every=a.eval_every, eval_episodes=a.eval_episodes, demos=a.demos)
    res = run_learn_bench(a.out, seeds=a.seeds, budget=budget, resume=a.resume, progress=not a.json)
    print(json.dumps(res) if a.json else format_report(res))


def _demos_collect(a):
    from expertnav.method.demos.collect import collect

    collect(expert=a.expert, world=a.world, n=a.n, seed=a.seed, out=a.out, overwrite=a.overwrite)


def _demos_stats(a):
    from expertnav.method.demos.stats import demo_stats

    demo_stats(a.dir, png=a.png)


def _demos_teleop(a):
    from expertnav.method.demos.teleop import run_teleop

    run_teleop(world=a.world, out=a.out, backend=a.backend, seed=a.seed, episodes=a.episodes)


def _demos_import_bag(a):
    from expertnav.method.demos.rosbag import import_bag

    path = import_bag(a.bag, out=a.out, goal=a.goal, scan_topic=a.scan, odom_topic=a.odom, cmd_topic=a.cmd,
                      world=a.world, overwrite=a.overwrite)
    print(path)


def _fit(a):
    if a.model == "nonlinear":
        from expertnav.method.nonlinear import NonlinearFitConfig, fit_command

        fit_command(a.dir, out=a.out or "nonlinear.yaml", cfg=NonlinearFitConfig(holdout=a.holdout, seed=a.seed))
    else:
        from expertnav.method.features import fit_command

        fit_command(a.dir, out=a.out or "coefficients.yaml")


def _train(a):
    from expertnav.method.training import train_command

    train_command(config=a.config, out=a.out, steps=a.steps, seed=a.seed, resume=a.resume, device=a.device)


def _evaluate(a):
    from expertnav.experiments.evaluate import evaluate_run

    evaluate_run(a.run_dir, demos=a.demos, world=a.world, episodes=a.episodes, coefficients=a.coefficients,
                 routes=a.routes, routes_world=a.routes_world, suite=a.suite, suite_size=a.suite_size)


def _route(a):
    from expertnav.experiments.routes import format_route, run_route

    print(format_route(run_route(a.run, a.world, a.start, a.goal, controller=a.controller, out=a.out, seed=a.seed)))


def _routes_eval(a):
    from expertnav.experiments.routes import evaluate_routes, load_route_policy, sim_settings

    policy, sim = load_route_policy(a.run) if a.run else (None, None)
    if len(a.distance) != 2 or not 0 <= a.distance[0] <= a.distance[1]:
        raise ValueError(f"--distance: expected MIN,MAX with 0 <= MIN <= MAX, got {a.distance}")
    evaluate_routes(policy, a.world, n=a.routes, seed=a.seed, distance=a.distance, sim_config=sim_settings(sim),
                    out_dir=a.out)
    print(f"{a.out}/routes.json")


def _clean(a):
    from expertnav.experiments.cleaning import clean_command

    clean_command(a.run, a.world, width=a.width, out=a.out, controller=a.controller, start=a.start,
                  progress=not a.no_progress, overlap=a.overlap, edge_clearance=a.edge_clearance)


def _figures(a):
    from expertnav.experiments.figures import plot_runs

    for path in plot_runs(a.runs, a.out, x=a.x):
        print(path)


def _reproduce(a):
    import shlex

    from expertnav.experiments.reproduce import reproduce

    reproduce(out=a.out, seeds=a.seeds, budget=a.budget, backend=a.backend, quick=a.quick,
              ray_address=a.ray_address, ddpg=a.ddpg, peer=a.peer, workers=a.workers, recipe=a.recipe,
              command="expertnav " + shlex.join(a.argv))  # the arguments as given, for DIR/command.txt


def _export(a):
    from expertnav.deploy.export import export_onnx

    print(export_onnx(a.run_dir, a.onnx))


def _ros_run(a):
    from expertnav.deploy.ros.node import run_node

    try:
        run_node(policy=a.policy, rate=a.rate, stale_s=a.stale, scan_yaw_offset=a.scan_yaw_offset,
                 over_range_free=a.over_range_free, lookahead=a.lookahead, plan_on_map=a.plan_on_map)
    except ImportError as e:  # no rospy: say how to install it instead of a traceback
        raise SystemExit(f"expertnav: error: {e}") from None
    except KeyboardInterrupt as e:  # Ctrl-C, also while rospy waits for a master: say why, in one line
        print(f"expertnav: interrupted{f': {e}' if str(e) else ''}", file=sys.stderr)
        raise SystemExit(130) from None


def _ros2_run(a):
    from expertnav.deploy.ros2 import import_rclpy

    try:
        import_rclpy()
    except ImportError as e:  # no rclpy (the ros2 extra), or one that does not load: one line naming the extra
        print(f"expertnav: error: `expertnav ros2 run` needs ROS 2: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    from expertnav.deploy.ros2.node import run_node

    try:
        run_node(policy=a.policy, rate=a.rate, stale_s=a.stale, scan_yaw_offset=a.scan_yaw_offset,
                 over_range_free=a.over_range_free, cmd_vel_stamped=a.cmd_vel_stamped, lookahead=a.lookahead,
                 plan_on_map=a.plan_on_map, ros_args=a.ros_args)
    except ImportError as e:  # a checkpoint without torch: the message names the extra
        raise SystemExit(f"expertnav: error: {e}") from None


def _split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """(expertnav's arguments, ROS 2 arguments from ``--ros-args`` on), as ``ros2 run`` splits them."""
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        return argv[:i], argv[i:]
    return argv, []


# ----------------------------------------------------------------------------- parser
def _policy_args(s) -> None:
    g = s.add_mutually_exclusive_group()
    g.add_argument("--run", default=None, metavar="RUN",
                   help="the policy: a run folder, a .pt checkpoint or an .onnx file")
    g.add_argument("--policy", default=None, metavar="FILE|pretrained", dest="run",
                   help="the same as --run; 'pretrained': the policy shipped with expertnav")
    s.add_argument("--world", default="expert_hall", help="a bundled name or a world file")


def _node_options(s, prefix: str) -> None:
    """The options the ROS 1 and ROS 2 nodes share (``prefix``: ROS 1's private ``~``)."""
    s.add_argument("--policy", required=True, metavar="FILE|pretrained",
                   help="an .onnx file, 'pretrained' (shipped with expertnav), a .pt checkpoint or a run folder")
    s.add_argument("--scan-yaw-offset", type=float, default=None, metavar="RAD",
                   help="the lidar's heading in the robot frame (pi: facing backwards); "
                        f"default: the {prefix}scan_yaw_offset parameter, else 0")
    s.add_argument("--over-range-free", action="store_true", default=None,
                   help="finite ranges above range_max mean no return (10 m), not invalid; "
                        f"default: the {prefix}over_range_is_free parameter, else false")
    s.add_argument("--lookahead", type=float, default=None, metavar="M",
                   help=f"m along a path to the waypoint handed to the policy; default: the {prefix}lookahead "
                        "parameter, else 1.0")
    s.add_argument("--plan-on-map", action="store_true", default=None,
                   help=f"plan goals on the map topic's OccupancyGrid and follow the plan; default: the "
                        f"{prefix}plan_on_map parameter, else false (docs/robot.md)")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="expertnav", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)

    s = sub.add_parser("run", help="the main job: demos -> fit -> train -> evaluate -> report")
    s.add_argument("--out", default="runs/main")
    s.add_argument("--quick", action="store_true", help="a tiny budget for a first look")
    s.add_argument("--seed", type=int, default=0)
    s.set_defaults(fn=_run)

    s = sub.add_parser("drive", help="a short simulated drive with a go-to-goal controller; writes a PNG")
    s.add_argument("--world", default="training_arena")
    s.add_argument("--out", default="runs/drive.png")
    s.add_argument("--steps", type=_positive_int, default=300)
    s.add_argument("--seed", type=int, default=0)
    s.set_defaults(fn=_drive)

    w = sub.add_parser("worlds", help="list, draw, generate or export the worlds")
    w = w.add_subparsers(dest="sub", required=True)
    s = w.add_parser("list")
    s.set_defaults(fn=_worlds_list)
    s = w.add_parser("show", help="draw a world, a world file or a map_server map (its YAML) to a PNG")
    s.add_argument("name", help="a bundled name, a world file or a map_server map's YAML file")
    s.add_argument("--out", default=None, help="default: runs/worlds/NAME.png")
    s.set_defaults(fn=_worlds_show)
    s = w.add_parser("generate", help="write a generated building floor as a world file (docs/worlds.md)")
    s.add_argument("--seed", type=int, required=True, help="an integer >= 0: the floor is a function of it")
    s.add_argument("--out", required=True, metavar="W.yaml")
    s.add_argument("--size", type=_floats, default=(30.0,), metavar="W[,H]", help="floor size, m (default 30: 30 x 30)")
    s.set_defaults(fn=_worlds_generate)
    s = w.add_parser("export-map", help="write a world's static obstacles as a map_server map (PGM + YAML)")
    s.add_argument("name", help="a bundled name or a world file")
    s.add_argument("--out", required=True, metavar="DIR", help="writes DIR/NAME.pgm and DIR/NAME.yaml")
    s.add_argument("--resolution", type=_positive_float, default=0.05, help="m per cell (default 0.05)")
    s.set_defaults(fn=_worlds_export_map)

    b = sub.add_parser("bench", help="benchmarks").add_subparsers(dest="sub", required=True)
    s = b.add_parser("sim", help="env-steps/s: single, batched 16/64/256, IR-SIM")
    s.add_argument("--json", action="store_true")
    s.add_argument("--seconds", type=float, default=3.0, help="time per measurement")
    s.add_argument("--no-irsim", action="store_true")
    s.add_argument("--world", default="training_arena",
                   help="a world name or file, or building_map (a 60 m x 40 m floor as a 0.05 m occupancy grid)")
    s.set_defaults(fn=_bench_sim)
    s = b.add_parser("train", help="updates/s at batch 42: ours, naive PyTorch, SB3")
    s.add_argument("--json", action="store_true")
    s.add_argument("--updates", type=_positive_int, default=400)
    s.add_argument("--no-sb3", action="store_true")
    s.set_defaults(fn=_bench_train)
    s = b.add_parser("ceiling", help="the fastest one-thread update these networks allow here, against SB3")
    s.add_argument("--json", action="store_true")
    s.add_argument("--updates", type=_positive_int, default=400)
    s.add_argument("--no-sb3", action="store_true")
    s.set_defaults(fn=_bench_ceiling)
    s = b.add_parser("learn", help="success against training minutes: ours (make run's training) and SB3's TD3")
    s.add_argument("--seeds", type=_positive_int, default=3)
    s.add_argument("--minutes", type=_positive_float, default=15.0,
                   help="training clock per run, evaluations excluded (default 15)")
    s.add_argument("--eval-every", type=_positive_int, default=8000, help="env steps between evaluations")
    s.add_argument("--eval-episodes", type=_positive_int, default=100, help="fixed pairs per evaluation")
    s.add_argument("--demos", type=_positive_int, default=160, help="scripted demonstrations for E and the fit")
    s.add_argument("--out", default="runs/bench_learn")
    s.add_argument("--resume", action="store_true", help="keep finished runs, continue an interrupted one")
    s.add_argument("--json", action="store_true", help="print the report as JSON (and no progress bars)")
    s.set_defaults(fn=_bench_learn)

    g = sub.add_parser("diagnose", help="diagnostics of a trained run").add_subparsers(dest="sub", required=True)
    s = g.add_parser("stalls", help="why the policy stands still: stalls in its timeouts, the reward of standing, "
                                    "its critic's values there (needs the run's checkpoints/state.pt)")
    s.add_argument("run_dir")
    s.add_argument("--world", default=None, help="world of the fixed pairs (default: the run's training world)")
    s.add_argument("--episodes", type=_positive_int, default=100, help="fixed pairs")
    s.add_argument("--no-scenarios", action="store_true", help="leave out the scenarios/ worlds")
    s.add_argument("--out", default=None, metavar="JSON", help="also write the report as JSON")
    s.set_defaults(fn=_diagnose_stalls)

    d = sub.add_parser("demos", help="expert demonstrations").add_subparsers(dest="sub", required=True)
    s = d.add_parser("collect", help="record demonstrations of a scripted expert")
    s.add_argument("--expert", default="scripted", choices=["scripted"])
    s.add_argument("--world", default="expert_hall")
    s.add_argument("--n", type=int, default=160)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", required=True)
    s.add_argument("--overwrite", action="store_true",
                   help="replace an earlier scripted collection's demo_0000.json .. in OUT, never a teleop or bag "
                        "demo (default: refuse *.json files there)")
    s.set_defaults(fn=_demos_collect)
    s = d.add_parser("stats", help="counts and a PNG of all trajectories")
    s.add_argument("dir")
    s.add_argument("--png", default=None, help="default: DIR/trajectories.png")
    s.set_defaults(fn=_demos_stats)
    s = d.add_parser("teleop", help="drive the robot yourself and record")
    s.add_argument("--world", default="expert_hall")
    s.add_argument("--out", required=True)
    s.add_argument("--backend", default="auto", choices=["auto", "terminal", "window"])
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--episodes", type=int, default=0, help="stop after this many goals (0: until quit)")
    s.set_defaults(fn=_demos_teleop)
    s = d.add_parser("import-bag", help="convert a ROS 1/2 bag into a demonstration file")
    s.add_argument("bag")
    s.add_argument("--scan", default="/scan")
    s.add_argument("--odom", default="/odom")
    s.add_argument("--cmd", default="/cmd_vel")
    s.add_argument("--goal", type=_floats, default=None, help="X,Y (default: the last odometry position)")
    s.add_argument("--world", default="real", help="world name recorded in the header")
    s.add_argument("--out", required=True)
    s.add_argument("--overwrite", action="store_true", help="replace the output file if it exists (default: refuse)")
    s.set_defaults(fn=_demos_import_bag)

    s = sub.add_parser("fit", help="fit o_v, o_w, phi_v, phi_w (eqs 6-9), or a non-linear model, from a demo folder")
    s.add_argument("dir")
    s.add_argument("--model", choices=("linear", "nonlinear"), default="linear",
                   help="linear: the coefficients of eqs 6-9 (default); nonlinear: an MLP of (l_min, theta), "
                   "validated on held-out files against the linear fit and a constant")
    s.add_argument("--out", default=None, help="default coefficients.yaml (linear) or nonlinear.yaml (nonlinear)")
    s.add_argument("--holdout", type=float, default=0.25, help="nonlinear: share of files held out (default 0.25)")
    s.add_argument("--seed", type=int, default=0, help="nonlinear: seed of the file split and the MLP (default 0)")
    s.set_defaults(fn=_fit)

    s = sub.add_parser("train", help="train TD3/DDPG")
    s.add_argument("--config", default=None, help="YAML config (default: the run's config.yaml with --resume, else "
                   "expertnav/configs/ours_w_buffer.yaml, which reads its demos from runs/demos)")
    s.add_argument("--out", required=True, metavar="RUN_DIR",
                   help="the run folder: config.yaml, metrics.jsonl, tb/, checkpoints/ (latest.pt: the policy, "
                        "at the end the best-validated actor; last.pt: the last one), done.json")
    s.add_argument("--steps", type=_positive_int, default=None, help="env steps in all (overrides train.steps)")
    s.add_argument("--seed", type=int, default=None, help="overrides train.seed")
    s.add_argument("--resume", action="store_true",
                   help="continue RUN_DIR from its last checkpoint, bit for bit (a larger --steps trains further)")
    s.add_argument("--device", default=None, help="cpu (default), cuda or cuda:N (overrides agent.device)")
    s.set_defaults(fn=_train)

    s = sub.add_parser("evaluate", help="Tables 4-5 and Figures 4-5 for a run")
    s.add_argument("run_dir")
    s.add_argument("--demos", required=True)
    s.add_argument("--world", default=None, help="world for the generalization run")
    s.add_argument("--episodes", type=_positive_int, default=100)
    s.add_argument("--coefficients", default=None, metavar="FILE",
                   help="coefficients.yaml for r_ep (default: the checkpoint's, else the paper's Table 3); "
                        "give every method of a comparison the same one")
    s.add_argument("--routes", type=_positive_int, default=None, metavar="K",
                   help="also K long routes (6-30 m) by the policy with the planner, the bare policy and pure "
                        "pursuit: eval/routes.json, eval/routes.png")
    s.add_argument("--routes-world", default="expert_hall", metavar="W", help="the world of --routes")
    s.add_argument("--suite", choices=["buildings", "buildings_planned"], default=None,
                   help="also the buildings suite: held-out generated floors, success / collision / timeout by "
                        "category (eval/buildings.json, eval/buildings.png); buildings_planned: the same tasks "
                        "with the policy handed waypoints along the global plan (eval/buildings_planned.*)")
    s.add_argument("--suite-size", type=_positive_int, default=None, metavar="N",
                   help="floors of --suite (default 200)")
    s.set_defaults(fn=_evaluate)

    s = sub.add_parser("route", help="one route by a policy following a global plan; prints the result, draws it")
    _policy_args(s)
    s.add_argument("--start", type=_floats, required=True, metavar="X,Y,YAW")
    s.add_argument("--goal", type=_floats, required=True, metavar="X,Y")
    s.add_argument("--controller", default="policy", choices=["policy", "bare", "pure-pursuit"],
                   help="policy: the policy given waypoints along the plan; bare: the final goal only; "
                        "pure-pursuit: the plan tracked by pure pursuit (no --run)")
    s.add_argument("--out", default=None, metavar="PNG", help="draw the plan and the drive over the map")
    s.add_argument("--seed", type=int, default=0, help="the simulator's seed (movers, lidar noise)")
    s.set_defaults(fn=_route)

    s = sub.add_parser("routes-eval", help="long routes (6-30 m) by a policy with the planner, the bare policy "
                                           "and pure pursuit; writes OUT/routes.json and routes.png")
    s.add_argument("run", nargs="?", default=None,
                   help="a run folder, a .pt or an .onnx file (none: pure pursuit only)")
    s.add_argument("--world", default="expert_hall")
    s.add_argument("--routes", type=_positive_int, default=50, metavar="K")
    s.add_argument("--distance", type=_floats, default=(6.0, 30.0), metavar="MIN,MAX",
                   help="straight-line start-goal distance, m (default 6,30)")
    s.add_argument("--seed", type=int, default=20221011, help="seed of the routes")
    s.add_argument("--out", required=True, metavar="DIR")
    s.set_defaults(fn=_routes_eval)

    s = sub.add_parser("clean", help="clean a world: coverage path driven by the policy; "
                                     "writes OUT/coverage.json and coverage.png")
    _policy_args(s)
    s.add_argument("--width", type=_positive_float, default=0.5, help="cleaning width across the heading, m")
    s.add_argument("--overlap", type=float, default=0.0, help="m by which neighbouring lanes overlap")
    s.add_argument("--edge-clearance", type=_positive_float, default=None,
                   help="m from obstacles to the edge passes (default 0.35 for the policy, 0.4 for pure pursuit; "
                        "the collision distance is 0.3)")
    s.add_argument("--out", required=True, metavar="DIR")
    s.add_argument("--controller", default="policy", choices=["policy", "pure-pursuit"])
    s.add_argument("--start", type=_floats, default=None, metavar="X,Y,YAW",
                   help="default: the world's start, else near its spawn region's lower-left corner")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.set_defaults(fn=_clean)

    s = sub.add_parser("figures", help="Figures 6-7 (Q curves) and learning curves of hand-trained runs")
    s.add_argument("runs", nargs="+", metavar="RUN", help="a run folder (or its metrics.jsonl); LABEL=RUN: "
                   "the runs of one LABEL are seeds of one curve (default label: RUN)")
    s.add_argument("--out", required=True, metavar="PNG",
                   help="the Q curves; the learning curves go beside it, as NAME_learning_curves.png")
    s.add_argument("--x", default="wall", choices=["wall", "step", "both"], help="x axis of the Q curves")
    s.set_defaults(fn=_figures)

    s = sub.add_parser("reproduce", help="the paper's whole comparison")
    s.add_argument("--out", required=True)
    s.add_argument("--seeds", type=_positive_int, default=3)
    s.add_argument("--budget", type=_positive_int, default=None, help="env steps per run")
    s.add_argument("--backend", default="local", choices=["local", "ray"])
    s.add_argument("--ray-address", default=None,
                   help="a running cluster's HOST:PORT or 'auto' (default: a private local Ray instance)")
    s.add_argument("--ddpg", action="store_true", help="also the DDPG variants")
    s.add_argument("--peer", action="store_true", help="also Stable-Baselines3's TD3 on hc_obs (a benchmark)")
    s.add_argument("--workers", type=_positive_int, default=None,
                   help="runs at once, local processes or Ray tasks (default: one per core)")
    s.add_argument("--recipe", default="default", choices=["default", "paper"],
                   help="the training recipe under every method: recipe.yaml (default) or the paper's, paper.yaml")
    s.add_argument("--quick", action="store_true")
    s.set_defaults(fn=_reproduce)

    s = sub.add_parser("export", help="export the actor to ONNX")
    s.add_argument("run_dir")
    s.add_argument("--onnx", required=True)
    s.set_defaults(fn=_export)

    r = sub.add_parser("ros", help="ROS bridge").add_subparsers(dest="sub", required=True)
    s = r.add_parser("run", help="ROS 1 node: /scan, /odom, /move_base_simple/goal or /plan -> /cmd_vel")
    s.add_argument("--rate", type=float, default=10.0)
    s.add_argument("--stale", type=float, default=0.5, help="inputs older than this stop the robot, s")
    _node_options(s, "~")
    s.set_defaults(fn=_ros_run)

    r = sub.add_parser("ros2", help="ROS 2 bridge (the ros2 extra)").add_subparsers(dest="sub", required=True)
    s = r.add_parser("run", help="ROS 2 node: scan, odom, goal_pose or plan -> cmd_vel; ROS arguments after --ros-args",
                     epilog="ROS 2 arguments go last: --ros-args -r scan:=/front/scan -p cmd_vel_stamped:=true "
                            "(parameters: rate, stale, scan_yaw_offset, over_range_is_free, cmd_vel_stamped, "
                            "base_frame, lookahead, plan_on_map, map_to_odom; docs/robot.md)")
    s.add_argument("--rate", type=float, default=None, metavar="HZ", help="default: the rate parameter, else 10")
    s.add_argument("--stale", type=float, default=None, metavar="S",
                   help="inputs older than this stop the robot, s; default: the stale parameter, else 0.5")
    _node_options(s, "")
    s.add_argument("--cmd-vel-stamped", action="store_true", default=None,
                   help="publish geometry_msgs/TwistStamped (Nav2's default since Jazzy) instead of Twist; "
                        "default: the cmd_vel_stamped parameter, else false")
    s.set_defaults(fn=_ros2_run)
    return p


def main(argv: list[str] | None = None) -> int:
    argv, ros_args = _split_ros_args(list(sys.argv[1:] if argv is None else argv))
    parser = build_parser()
    args = parser.parse_args(argv)
    if ros_args and args.fn is not _ros2_run:
        parser.error("--ros-args is for `expertnav ros2 run`")
    args.ros_args = ros_args
    args.argv = argv  # the command's arguments as given (sys.argv[1:] from the shell)
    try:
        args.fn(args)
    except ModuleNotFoundError as e:  # an extra is not installed: name it, no traceback
        extra = missing_extra(e)
        if extra is None or os.environ.get("EXPERTNAV_DEBUG"):
            raise
        cmd = " ".join(x for x in (args.cmd, getattr(args, "sub", None)) if x)
        print(f"expertnav: error: `expertnav {cmd}` needs {e.name}, which is not installed: "
              f"pip install 'expertnav[{extra}]'", file=sys.stderr)
        return 2
    except (ValueError, OSError, RuntimeError) as e:  # bad input: a clear message, no traceback
        if os.environ.get("EXPERTNAV_DEBUG"):
            raise
        print(f"expertnav: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("expertnav: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
