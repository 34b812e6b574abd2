"""Markdown reports: the main job's (``make run``) and the paper comparison's (``reproduce``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Iterable, Mapping, Optional, Sequence

import numpy as np

from expertnav.experiments.paper import DDPG_METHODS, METHODS, TABLE3, TABLE4, TABLE5
from expertnav.experiments.verdicts import CLAIM_RULE, Q_RULE, MeanCI, Saturation, format_ci, lowest_claim, mean_ci

COMMAND = "command.txt"  #: in a comparison's folder: the command line(s) that produced it, one a line
OURS = ("ours_w_buffer", "ours_wo_buffer")  #: the paper's expert-feature methods
BASELINES = ("hc_wo_obs", "hc_w_obs", "r1", "r2")  #: the paper's other methods, which its claims beat

T4_ROWS = [("Mean v_delta", "v_delta_mean"), ("S.D. v_delta", "v_delta_sd"), ("Mean w_delta", "w_delta_mean"),
           ("S.D. w_delta", "w_delta_sd"), ("MAE v (m/s)", "mae_v"), ("MAE abs w (rad/s)", "mae_abs_w")]
#: the paper's rows, and (not in the paper) step_delta and L2 over the successful episodes only: a
#: policy that crashes early scores a small step_delta and L2 over all episodes
T5_ROWS = [("Mean step_delta", "step_delta_mean"), ("S.D. step_delta", "step_delta_sd"),
           ("Mean step_delta, successes only", "step_delta_success_mean"),
           ("Mean r_ep", "r_ep_mean"), ("S.D. r_ep", "r_ep_sd"), ("Mean v", "v_mean"), ("S.D. v", "v_sd"),
           ("Mean abs w", "w_mean"), ("S.D. abs w", "w_sd"), ("Mean L2", "l2_mean"), ("S.D. L2", "l2_sd"),
           ("Mean L2, successes only", "l2_success_mean"),
           ("Sum L2", "l2_total"), ("success", "success"), ("collision", "collision"), ("timeout", "timeout")]


def _load(path: Path) -> Optional[dict]:
    return json.loads(path.read_text()) if path.exists() else None


def _ci(values: Sequence[Optional[float]], digits: int = 2) -> str:
    """'mean [lo, hi]' over the seeds' ``values`` (95% t interval), 'mean (n=1)' for one seed."""
    return format_ci(mean_ci(values), digits)


def _num(x: Optional[float], digits: int = 2) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _rate_ci(values: Sequence[Optional[float]]) -> str:
    """:func:`_ci` of fractions, the interval clipped to [0, 1] (a t interval of few seeds can overrun it)."""
    m, lo, hi, n = mean_ci(values)
    return format_ci(MeanCI(m, max(lo, 0.0), min(hi, 1.0), n))


def _same_or_ci(values: Sequence[Optional[float]], digits: int = 2) -> str:
    """One value when all are the same (the expert's row of every run of a comparison), else mean [CI]."""
    vals = [v for v in values if v is not None]
    if vals and np.ptp(vals) <= 1e-9 * max(1.0, float(np.max(np.abs(vals)))):
        return f"{vals[0]:.{digits}f}"
    return _ci(vals, digits)


def _with_paper(ours: str, paper: Optional[float]) -> str:
    return ours + (f" (paper {paper:.2f})" if paper is not None else "")


def _stored_train(runs: Iterable[Path], key: str, none: str) -> str:
    """The stored ``train.<key>`` of ``runs``: 'N', 'N1/N2' when they differ, ``none`` when no run
    has a config."""
    from expertnav.core.rundir import stored_config

    ns = {((stored_config(r) or {}).get("train") or {}).get(key) for r in runs} - {None}
    return "/".join(str(n) for n in sorted(ns)) if ns else none


def _eval_pairs(runs: Iterable[Path]) -> str:
    """'N' fixed evaluation pairs of ``runs`` (their stored ``train.eval_episodes``), 'N1/N2' when they
    differ, 'the' when no run has a config."""
    return _stored_train(runs, "eval_episodes", "the")


def _t5(row: dict) -> dict:
    """Our table5.json 'policy' row under the paper's key names."""
    out = dict(row)
    for ours, paper in (("abs_w_mean", "w_mean"), ("abs_w_sd", "w_sd")):
        if ours in row and paper not in row:
            out[paper] = row[ours]
    return out


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _coefficients_table(demos: Path) -> str:
    import yaml

    c = yaml.safe_load((demos / "coefficients.yaml").read_text())
    rows = [[k, f"{c['ratio_mean'][k]:.4f}", f"{c['least_squares'][k]:.4f}", f"{TABLE3[k]:.4f}"]
            for k in ("o_v", "o_w", "phi_v", "phi_w")]
    return (f"Fitted on {c.get('files', '?')} files, {c['samples']} samples (paper: 160 files, 6448 samples; "
            f"a human expert, ours is the scripted expert).\n\n"
            + _table(["coefficient", "ratio mean (eqs 6-9, used)", "least squares", "paper Table 3"], rows))


def _nonlinear_section(demos: Path) -> list[str]:
    """The non-linear model's held-out errors beside the linear fit's and a constant's, when the
    comparison fitted one (``demos/nonlinear.yaml``)."""
    from expertnav.method.nonlinear import format_fit, load_model

    path = demos / "nonlinear.yaml"
    if not path.exists():
        return []
    return ["## Non-linear expert features (not in the paper)\n",
            "An MLP of (l_min, theta) in place of eqs 2-9 (docs/paper.md, \"Non-linear expert features\"), "
            "validated on held-out demonstration files:\n", "```", format_fit(load_model(path).info), "```", ""]


def _final_eval(run: Path) -> Optional[dict]:
    done = _load(run / "done.json")
    return done.get("final_eval") if done else None


def _runs_for(out: Path, method: str, seeds: int) -> list[Path]:
    return [out / "runs" / method / f"seed_{s}" for s in range(seeds) if (out / "runs" / method / f"seed_{s}").exists()]


def _command_block(out: Path) -> list[str]:
    """The command line(s) of ``DIR/command.txt`` in a code block: the first started the job, any
    later ones continued it."""
    path = out / COMMAND
    lines = [line for line in path.read_text().splitlines() if line.strip()] if path.exists() else []
    if not lines:
        return [f"Command line: not recorded (this folder has no {COMMAND}).\n"]
    more = " (the first started it, the later ones continued it)" if len(lines) > 1 else ""
    return [f"Produced by{more}:\n", "```", *lines, "```", ""]


def _saturations(runs: Mapping[str, Sequence[Path]]) -> dict[str, list[Optional[Saturation]]]:
    """Each run's Q-saturation point (:func:`~expertnav.experiments.verdicts.q_saturation`), by
    method, in seed order; None for a run without train records."""
    from expertnav.experiments.figures import metrics_path, read_metrics
    from expertnav.experiments.verdicts import q_saturation

    return {m: [q_saturation(read_metrics(r, "train")) if metrics_path(r).is_file() else None for r in rs]
            for m, rs in runs.items()}


def _per_seed(runs: Sequence[Path], values: Sequence[Optional[float]], digits: int) -> str:
    """'0: v0, 1: v1, ...' by seed number (the run folders' seed_<s>), '-' where a seed has none."""
    return ", ".join(f"{r.name.removeprefix('seed_')}: {'-' if v is None else f'{v:.{digits}f}'}"
                     for r, v in zip(runs, values))


def _q_section(runs: Mapping[str, Sequence[Path]], sat: Mapping[str, Sequence[Optional[Saturation]]],
               labels: Mapping[str, str]) -> list[str]:
    """The Q-saturation table: per method the step and the wall clock (s) of saturation, mean [95%
    CI] over seeds and per seed."""
    rows = []
    for m, rs in runs.items():
        steps = [x.step if x else None for x in sat[m]]
        walls = [x.wall if x else None for x in sat[m]]
        rows.append([labels.get(m, m), _ci(steps, 0), _per_seed(rs, steps, 0), _ci(walls, 0),
                     _per_seed(rs, walls, 0)])
    return ["## Q saturation (Figures 6-7)\n",
            f"Rule: {Q_RULE}. Wall: the run's clock at that record (s, its evaluations included). Mean and 95% "
            "CI over seeds, and each seed's value (seed: value).\n",
            _table(["method", "saturation step (env steps)", "per seed", "saturation wall (s)", "per seed"], rows), ""]


def _paper_lowest(table: Mapping[str, Mapping[str, float]], key: str, who: str, among: Sequence[str],
                  absolute: bool = False) -> str:
    """' Paper: A x, lowest other B y.' from the paper's ``table`` (``absolute``: of |value|)."""
    vals = {m: table[m][key] for m in among if key in table.get(m, {})}
    vals = {m: abs(v) if absolute else v for m, v in vals.items()}
    others = {m: v for m, v in vals.items() if m != who}
    if who not in vals or not others:
        return ""
    best = min(others, key=others.get)
    return f" Paper: {METHODS[who][0]} {vals[who]:.2f}, lowest other {METHODS[best][0]} {others[best]:.2f}."


def _claim_line(tag: str, claim: str, values: Mapping[str, Sequence[Optional[float]]], who: str,
                among: Sequence[str], labels: Mapping[str, str], digits: int = 2, paper: str = "") -> str:
    """One claim's line: '- (tag) claim: **verdict**. statistic.' over the methods of ``among`` that ran."""
    v = lowest_claim({m: values[m] for m in among if m in values}, who, labels, digits)
    return f"- **({tag})** {claim}: **{v.verdict}**. {v.text}.{paper}"


def _claims_section(t4: Mapping[str, list], t5: Mapping[str, list],
                    sat: Mapping[str, Sequence[Optional[Saturation]]], labels: Mapping[str, str]) -> list[str]:
    """Verdicts on the paper's claims over those of its six TD3 methods (:data:`OURS` against
    :data:`BASELINES`) that ran (the keys of ``sat``): (a) the lowest mean L2 (Table 5), (b) the
    smallest action deltas (Table 4), (c) Q saturating first with the expert buffer (Figures 6-7)."""
    paper = OURS + BASELINES
    ran = [m for m in paper if m in sat]
    l2 = {m: [t.get("l2_mean") for t in ts] for m, ts in t5.items()}
    lines = []
    for who in OURS:
        lines.append(_claim_line("a", f"{labels[who]} drives closest to the expert, the lowest mean L2 (Table 5, m) "
                                      "beside the baselines", l2, who, (who,) + BASELINES, labels,
                                 paper=_paper_lowest(TABLE5, "l2_mean", who, (who,) + BASELINES)))
    for key, name in (("v_delta_mean", "|mean v_delta| (m/s)"), ("w_delta_mean", "|mean w_delta| (rad/s)")):
        delta = {m: [abs(t[key]) if t and t.get(key) is not None else None for t in ts] for m, ts in t4.items()}
        for who in OURS:
            lines.append(_claim_line("b", f"{labels[who]} has the smallest {name} (Table 4) beside the baselines",
                                     delta, who, (who,) + BASELINES, labels, digits=3,
                                     paper=_paper_lowest(TABLE4, key, who, (who,) + BASELINES, absolute=True)))
    for unit, field, digits in (("env steps", "step", 0), ("wall s", "wall", 0)):
        q = {m: [getattr(x, field) if x else None for x in xs] for m, xs in sat.items()}
        lines.append(_claim_line("c", f"{labels[OURS[0]]}'s Q saturates first ({unit}) of the paper's methods", q,
                                 OURS[0], paper, labels, digits))
        lines.append(_claim_line("c", f"{labels[OURS[0]]}'s Q saturates before {labels[OURS[1]]}'s ({unit})", q,
                                 OURS[0], OURS, labels, digits))
    return ["## The paper's claims\n",
            f"Over the paper's methods that ran ({', '.join(labels[m] for m in ran) or 'none'}; not the non-linear or "
            f"DDPG variants). Rule: {CLAIM_RULE}. Q saturation as in \"Q saturation\" below. \"Paper\": its "
            "own Tables 4-5, one run each, for comparison.\n", *lines, ""]


def _waypoint_rules(cleanings: Iterable[dict]) -> str:
    """Each cleaning controller's waypoint rule, from its result's ``rules``."""
    parts = []
    for c in cleanings:
        r = c.get("rules", {})
        turn = r.get("rotate_above_deg")
        parts.append(f"{c['controller']} {r.get('lookahead_m', float('nan')):g} m ahead"
                     + (f", turned to on the spot when more than {turn:g} degrees off the heading" if turn else ""))
    return "; ".join(parts)


def write_report(out: Path, methods: Sequence[str], seeds: int, demos: Path) -> Path:
    """DIR/report.md for `expertnav reproduce`: the command line, verdicts on the paper's claims,
    Tables 4-5 and the Q-saturation steps over seeds (mean and 95% CI) beside the paper's, figures."""
    from expertnav.experiments.figures import plot_learning_curves, plot_q_curves

    out = Path(out)
    labels = {**{k: v[0] for k, v in METHODS.items()}, **{k: v[0] for k, v in DDPG_METHODS.items()}}
    runs = {m: _runs_for(out, m, seeds) for m in methods}
    runs = {m: r for m, r in runs.items() if r}
    named = {labels.get(m, m): r for m, r in runs.items()}
    figs = {}
    peer = _load(out / "sb3_peer" / "result.json")
    baseline = {}
    gtg = _load(out / "go_to_goal.json")
    if gtg:
        baseline["go-to-goal"] = gtg["success"]
    if named:
        figs["learning"] = plot_learning_curves(named, out / "learning_curves.png", baseline=baseline or None)
        figs["q_wall"] = plot_q_curves(named, out / "fig6_fig7_q_wall.png", x="wall")
        figs["q_step"] = plot_q_curves(named, out / "fig6_fig7_q_steps.png", x="step")
    steps = _stored_train((r for rs in runs.values() for r in rs), "steps", "?")
    md = ["# expertnav: the paper's comparison\n", *_command_block(out),
          f"{seeds} seed(s) per method, {steps} env steps each (their train.steps); the mean over seeds and "
          f"its 95% confidence interval [lo, hi] (Student t over the per-seed values; \"n=1\": one seed, no "
          f"interval). "
          f"Paper numbers from Cimurs & Merchán-Cruz "
          f"(Sensors 2022), Tables 3-5. r1 and r2 are *candidates* for the paper's refs [38], [39] "
          f"(docs/paper.md, \"Baseline rewards\")."
          + ("".join(f" {labels[m]} is not in the paper (its section 7): its paper columns are blank."
                     for m in runs if m in labels and "nonlinear" in m)) + "\n"]
    claims_at = len(md)  # the verdicts go first, before the tables they are drawn from
    md += ["## Expert feature coefficients (Table 3)\n", _coefficients_table(demos), ""] + _nonlinear_section(demos)
    # success rates
    rows = []
    for m, rs in runs.items():
        ev = [_final_eval(r) for r in rs]
        ev = [e for e in ev if e]
        rows.append([labels.get(m, m), _rate_ci([e["success"] for e in ev]), _rate_ci([e["collision"] for e in ev]),
                     _rate_ci([e["timeout"] for e in ev]), str(len(ev))])
    if gtg:
        rows.append(["go-to-goal controller (no avoidance)", f"{gtg['success']:.2f}", f"{gtg['collision']:.2f}",
                     f"{gtg['timeout']:.2f}", "-"])
    if peer:
        rows.append([f"SB3 TD3, hc_obs ({peer['steps']} steps)", f"{peer['success']:.2f}",
                     f"{peer['collision']:.2f}", f"{peer['timeout']:.2f}", "1"])
    pairs = _eval_pairs(r for rs in runs.values() for r in rs)
    md += [f"## Goal reaching (training_arena, {pairs} fixed start/goal pairs 1.5-6 m apart)\n",
           "Fractions of the pairs at the final evaluation; the intervals clipped to [0, 1].\n",
           _table(["method", "success", "collision", "timeout", "seeds"], rows), ""]
    # Table 4
    t4 = {m: [_load(r / "eval" / "table4.json") for r in rs] for m, rs in runs.items()}
    header = ["metric"] + [labels.get(m, m) for m in runs]
    rows = []
    for name, key in T4_ROWS:
        row = [name]
        for m in runs:
            ours = _ci([t.get(key) for t in t4[m] if t])
            paper = TABLE4.get(m.replace("ddpg_", ""), {}).get(key) if not m.startswith("ddpg_") else None
            row.append(ours + (f" (paper {paper:.2f})" if paper is not None else ""))
        rows.append(row)
    md += ["## Table 4: action level, policy vs expert on every expert state\n",
           "v_delta = v_policy - v_expert, w_delta = |w_policy| - |w_expert|.\n", _table(header, rows), ""]
    # Table 5
    t5_files = {m: [_load(r / "eval" / "table5.json") for r in rs if (r / "eval" / "table5.json").exists()]
                for m, rs in runs.items()}
    t5 = {m: [_t5(t["policy"]) for t in ts] for m, ts in t5_files.items()}
    expert = [_t5(t["expert"]) for ts in t5_files.values() for t in ts if t.get("expert")]
    if peer and peer.get("table5"):
        t5["sb3_peer"] = [_t5(peer["table5"])]
        header.append("SB3 TD3 hc_obs")
    header.append("Expert (ours)")
    rows = []
    for name, key in T5_ROWS:
        row = [name]
        for m in t5:
            row.append(_with_paper(_ci([t.get(key) for t in t5[m]]), TABLE5.get(m, {}).get(key)))
        row.append(_with_paper(_same_or_ci([e.get(key) for e in expert]), TABLE5["expert"].get(key)))
        rows.append(row)
    md += ["## Table 5: trajectory level, from each expert file's start to its goal\n",
           "L2 = sum over policy positions of the distance to the nearest expert position (m). The "
           "successes-only rows (not in the paper) leave out the failed episodes: a collision ends early "
           "(small step_delta and L2), a timeout runs 500 steps (large ones). Expert (ours): the "
           "demonstrations themselves (v and |w| over their samples, r_ep of their transitions; the paper's "
           "expert: mean v 0.59, mean |w| 0.52).\n",
           _table(header, rows), ""]
    sat = _saturations(runs)
    md += _q_section(runs, sat, labels)
    md[claims_at:claims_at] = _claims_section(t4, {m: ts for m, ts in t5.items() if m in runs}, sat, labels)
    md += ["## Figures\n"]
    if figs:
        md += ["Learning curves (success / collision / timeout on the fixed pairs, against updates and wall "
               "time):\n", f"![learning curves]({figs['learning'].name})\n",
               "Figures 6-7 (max and mean Q of every logged batch) against wall time and against steps:\n",
               f"![Q vs wall]({figs['q_wall'].name})\n", f"![Q vs steps]({figs['q_step'].name})\n"]
    for m, rs in runs.items():
        for fig in ("fig4_trajectories.png", "fig5_scenarios.png"):
            p = rs[0] / "eval" / fig
            if p.exists():
                md.append(f"{labels.get(m, m)}, seed 0: ![{fig}]({p.relative_to(out)})\n")
    path = out / "report.md"
    path.write_text("\n".join(md) + "\n")
    return path


def _pct(x: Optional[float]) -> str:
    return "-" if x is None else f"{x:.0%}"


def navigation_section(out: Path, nav: dict) -> list[str]:
    """The main report's last section: long routes (the three controllers) and the cleaning of a
    world by the policy beside pure pursuit, from :func:`expertnav.experiments.pipeline.routes_and_cleaning`."""
    out = Path(out)
    results = nav["routes"] if isinstance(nav["routes"], list) else [nav["routes"]]
    rows = []
    for r in results:
        for name, c in r["controllers"].items():
            rows.append([r["world"], f"**{name}**" if name == "policy+planner" else name, _pct(c["success"]),
                         _pct(c["collision"]), _pct(c["timeout"]), _num(c["mean_time_s"], 1),
                         _num(c["mean_driven_length"], 1), _num(c["mean_replans"])])
    r = results[0]
    worlds = ", ".join(x["world"] for x in results)
    md = [f"## Long routes ({worlds}) and cleaning ({nav['cleaning'][next(iter(nav['cleaning']))]['world']})\n",
          f"{r['routes']} routes a world, start and goal {r['distance'][0]:g}-{r['distance'][1]:g} m apart, drawn "
          "reachable by the planner; the generated floor and the map_server map (site_map) are held out from "
          "training. *policy+planner*: the trained policy handed a waypoint 1 m ahead along the global plan (replanning "
          "when it strays 1 m, when the lidar sees the plan blocked, or after 10 s without progress); *bare "
          "policy*: the final goal only; *pure pursuit* (Coulter 1992): the same plan tracked at 0.5 m/s with a "
          "0.6 m lookahead. A route ends at the goal, at the first collision or after three times the plan's "
          "length at 0.5 m/s (docs/routes.md).\n",
          _table(["world", "controller", "success", "collision", "timeout", "mean time (s), successes",
                  "mean driven (m), successes", "mean replans"], rows), ""]
    for x in results:
        if x.get("figure"):
            md.append(f"{x['world']}: ![routes]({Path(x['figure']).relative_to(out)})\n")
    rows = []
    for key, c in nav["cleaning"].items():
        stop = c.get("stopped")
        rows.append([f"**{c['controller']}**" if key == "clean" else c["controller"], f"{c['coverage']:.1%}",
                     str(c["collisions"]), f"{c['time_s']:.0f}", f"{c['path_length_m']:.0f}",
                     f"{c['skipped_waypoints']} / {c['waypoints']}", f"{c.get('skipped_m', 0.0):.0f}",
                     "-" if not stop else f"({stop['x']:.1f}, {stop['y']:.1f}): {stop['reason']}"])
    first = next(iter(nav["cleaning"].values()))
    md += [f"Cleaning {first['world']} at a {first['width']:g} m width: edge passes along every wall and "
           f"obstacle and boustrophedon lanes, {first['planned_length_m']:.0f} m planned, driven leg by leg "
           f"(waypoints: {_waypoint_rules(nav['cleaning'].values())}; coverage: of the {first['floor_m2']:.0f} m² "
           "of reachable free floor; a collision is counted and the robot backs off to its last safe pose and rejoins "
           "the leg ahead: *passed by*, the metres of the path so left out and of the legs skipped).\n",
           _table(["controller", "coverage", "collisions", "time (s)", "driven (m)", "skipped waypoints",
                   "passed by (m)", "stopped"], rows), ""]
    for key, c in nav["cleaning"].items():
        png = Path(c["files"]["map"])
        md.append(f"{c['controller']}: ![coverage]({png.relative_to(out)})\n")
    md.append(f"Routes and cleaning took {nav['wall_s']:.0f} s of this run.\n")
    return md


#: the main job's targets (docs/results.md, "`make run`"): success and collisions on the fixed pairs,
#: minutes of training (evaluations excluded) and of the whole job
MAIN_TARGETS = {"success": 0.90, "collision": 0.03, "train_min": 10.0, "job_min": 15.0}


def _targets(ev: dict, done: dict, wall: float) -> list[str]:
    """The report's lines on this run against :data:`MAIN_TARGETS` (one seed; the target is a 3-seed mean)."""
    t = MAIN_TARGETS
    train_min = done.get("train_wall", float("nan")) / 60
    rows = [["success", f">= {t['success']:.0%}", f"{ev.get('success', float('nan')):.0%}",
             ev.get("success", -1) >= t["success"]],
            ["collision", f"<= {t['collision']:.0%}", f"{ev.get('collision', float('nan')):.0%}",
             ev.get("collision", 2) <= t["collision"]],
            ["training time", f"<= {t['train_min']:g} min", f"{train_min:.1f} min", train_min <= t["train_min"]],
            ["whole job", f"<= {t['job_min']:g} min", f"{wall / 60:.1f} min", wall / 60 <= t["job_min"]]]
    return ["Against the targets (their success and collision targets are means over 3 training seeds; "
            "this is one):\n",
            _table(["", "target", "this run", ""], [r[:3] + ["met" if r[3] else "**not met**"] for r in rows]), ""]


def write_main_report(out: Path, run: Path, demos: Path, baseline: dict, wall: float,
                      nav: Optional[dict] = None) -> Path:
    """OUT/report.md of the main job: the policy's goal-reaching rate beside go-to-goal, tables, plots,
    and (``nav``) long routes and cleaning."""
    from expertnav.experiments.figures import plot_learning_curves, plot_q_curves

    out, run = Path(out), Path(run)
    ev = _final_eval(run) or {}
    done = _load(run / "done.json") or {}
    t4 = _load(run / "eval" / "table4.json") or {}
    t5 = _load(run / "eval" / "table5.json") or {}
    gen = _load(run / "eval" / "generalization.json") or {}
    lc = plot_learning_curves({"ours w/ buffer": [run]}, out / "learning_curves.png",
                              baseline={"go-to-goal": baseline["success"]})
    q = plot_q_curves({"ours w/ buffer": [run]}, out / "q_curves.png", x="wall")
    n = baseline.get("episodes", 100)
    md = ["# expertnav: main job report\n",
          f"This run of the pipeline took {wall / 60:.1f} min (earlier, interrupted runs of it not counted): "
          f"scripted demonstrations in expert_hall, coefficient fit, "
          f"TD3 'ours w/ buffer' trained {done.get('step', '?')} env steps / {done.get('updates', '?')} updates "
          f"in {done.get('wall', 0) / 60:.1f} min, evaluation.\n",
          "## Does it reach the goal?\n",
          f"Deterministic policy on {n} fixed random start/goal pairs of training_arena, 1.5-6 m apart"
          + (f" (the policy is the actor with the best success on {n} separate validation pairs, from step "
             f"{ev.get('step')}; the last actor reached {done['last_eval']['success']:.0%})"
             if ev.get("selected") and done.get("last_eval") else "") + ":\n",
          _table(["controller", "success", "collision", "timeout"],
                 [["**trained policy (ours w/ buffer)**", f"**{ev.get('success', float('nan')):.0%}**",
                   f"{ev.get('collision', float('nan')):.0%}", f"{ev.get('timeout', float('nan')):.0%}"],
                  ["go-to-goal controller (no obstacle avoidance)", f"{baseline['success']:.0%}",
                   f"{baseline['collision']:.0%}", f"{baseline['timeout']:.0%}"]]), "",
          *_targets(ev, done, wall),
          f"![learning curves]({lc.name})\n",
          "## Expert feature coefficients\n", _coefficients_table(demos), ""]
    if t4:
        md += ["## Table 4 (action level)\n",
               _table(["metric", "ours", "paper (ours w/ buffer)"],
                      [[n_, _num(t4.get(k), 3), _num(TABLE4["ours_w_buffer"].get(k))] for n_, k in T4_ROWS]), ""]
    if t5:
        p, e = _t5(t5["policy"]), _t5(t5.get("expert") or {})
        md += ["## Table 5 (trajectory level, from each expert start to its goal in expert_hall)\n",
               "The successes-only rows are not in the paper: they leave out the failed episodes, which move "
               "step_delta and L2 either way (a collision ends early, a timeout runs 500 steps).\n",
               _table(["metric", "ours", "expert (ours)", "paper (ours w/ buffer)", "paper (expert)"],
                      [[n_, _num(p.get(k), 3), _num(e.get(k), 3), _num(TABLE5["ours_w_buffer"].get(k)),
                        _num(TABLE5["expert"].get(k))] for n_, k in T5_ROWS]), ""]
    if gen:
        md += [f"## Generalization ({gen.get('world', 'unseen world')})\n",
               "```\n" + json.dumps({k: v for k, v in gen.items() if not isinstance(v, list)}, indent=1) + "\n```\n"]
    md += ["## Figures\n", f"![Q]({q.name})\n"]
    for fig in ("fig4_trajectories.png", "fig5_scenarios.png"):
        if (run / "eval" / fig).exists():
            md.append(f"![{fig}]({(run / 'eval' / fig).relative_to(out)})\n")
    if nav:
        md += navigation_section(out, nav)
    path = out / "report.md"
    path.write_text("\n".join(md) + "\n")
    return path
