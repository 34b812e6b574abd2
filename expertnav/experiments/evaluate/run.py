"""The whole evaluation of a policy or a run folder: every table, figure and JSON file."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping, Optional, Union

import numpy as np

from expertnav.experiments.evaluate.common import (GENERALIZATION_SEED, _load_demos, _sim_config, _torch_threads, _write_json,
                                       as_policy, expert_positions, load_policy, resolve_coefficients)
from expertnav.experiments.evaluate.plots import plot_fig4, plot_fig5
from expertnav.experiments.evaluate.rollouts import check_replayable, skipped_phrase
from expertnav.experiments.evaluate.scenarios import default_generalization_world, evaluate_scenarios, generalization
from expertnav.experiments.evaluate.tables import table4, table5
from expertnav.core.fileio import atomic_dir, atomic_write, new_file_mode
from expertnav.core.rundir import stored_config
from expertnav.core.worlds import World, load_world

Coefficients = Union[None, str, os.PathLike, Mapping[str, float]]
#: what an evaluation writes: its folder holds these and nothing else (it is replaced as a whole)
EVAL_FILES = ("table4.json", "table5.json", "scenarios.json", "generalization.json", "summary.json",
              "trajectories.npz", "fig4_trajectories.png", "fig5_scenarios.png", "routes.json", "routes.png",
              "buildings.json", "buildings.png", "buildings_planned.json", "buildings_planned.png")


def _fmt(x, spec: str = ".2f") -> str:
    return "-" if x is None else format(x, spec)


def _pm(row: Mapping, key: str, sd_spec: str = ".2f") -> str:
    """'MEAN +- SD' of ``row[key + '_mean']`` and ``_sd``; '-' without a mean (no success to average)."""
    if row.get(key + "_mean") is None:
        return "-"
    return f"{_fmt(row[key + '_mean'])} +- {_fmt(row.get(key + '_sd'), sd_spec)}"


def format_summary(summary: Mapping) -> str:
    """The short table printed by :func:`evaluate_policy`."""
    t4, t5 = summary["table4"], summary["table5"]
    p, e = t5["policy"], t5["expert"]
    g = summary["generalization"]
    lines = [
        f"evaluation of {summary['label']} -> {summary['out_dir']}",
        f"Table 4 ({t4['samples']} samples): v_delta {_fmt(t4['v_delta_mean'])} +- {_fmt(t4['v_delta_sd'])} m/s, "
        f"w_delta {_fmt(t4['w_delta_mean'])} +- {_fmt(t4['w_delta_sd'])} rad/s "
        f"(MAE v {_fmt(t4['mae_v'])}, MAE signed w {_fmt(t4['mae_w'])}, MAE |w| {_fmt(t4.get('mae_abs_w'))})",
        f"Table 5 ({p.get('episodes', 0)} episodes){'':8s}{'policy':>14s}{'expert':>14s}",
    ]
    if p.get("episodes"):
        succ = "successes only"
        rows = [("step_delta", _pm(p, "step_delta", ".1f"), "-"),
                (f"  {succ}", _pm(p, "step_delta_success", ".1f"), "-"),
                ("r_ep", _pm(p, "r_ep", ".1f"), _pm(e, "r_ep", ".1f")),
                ("v (m/s)", _pm(p, "v"), _pm(e, "v")),
                ("|w| (rad/s)", _pm(p, "abs_w"), _pm(e, "abs_w")),
                ("L2 (m)", _pm(p, "l2", ".1f"), "-"),
                (f"  {succ}", _pm(p, "l2_success", ".1f"), "-"),
                ("sum L2 (m)", _fmt(p["l2_total"]), "-"),
                ("succ/coll/tout", f"{p['success']:.0%}/{p['collision']:.0%}/{p['timeout']:.0%}", "100%/0%/0%")]
        lines += [f"  {name:16s}{a:>20s}{b:>16s}" for name, a, b in rows]
    if t5.get("coefficients_source"):
        lines.append(f"r_ep coefficients: {t5['coefficients_source']}")
    if t5.get("skipped"):
        lines.append(f"Table 5 skipped {skipped_phrase(t5['skipped'])}")
    if summary.get("scenarios"):
        lines.append("scenarios: " + ", ".join(f"{s['world'].split('/')[-1]} {s['end']}" for s in summary["scenarios"]))
    lines.append(f"generalization in {g['world']} ({g['episodes']} pairs): success {g['success']:.0%}, "
                 f"collision {g['collision']:.0%}, timeout {g['timeout']:.0%}, "
                 f"mean path {g['mean_path_length']:.2f} m")
    from expertnav.experiments.evaluate.buildings import SUITES, format_buildings

    lines += [format_buildings(summary[name]) for name in SUITES if summary.get(name)]
    r = summary.get("routes")
    if r:
        lines.append(f"long routes in {r['world']} ({r['routes']}): " + "; ".join(
            f"{name} {c['success']:.0%} success, {c['collision']:.0%} collision"
            for name, c in r.items() if isinstance(c, dict)))
    return "\n".join(lines)


def _check_generalization(world, episodes) -> None:
    """Refuse a generalization world that does not load (WorldError lists the bundled names) and an
    episode count below 1 (0 pairs give NaN rates, a negative one an error deep in the simulator)."""
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes (generalization pairs) must be a whole number >= 1, got {episodes!r}")
    if not isinstance(world, World):
        load_world(world)


def _check_out_dir(out: Path) -> None:
    """An evaluation replaces its whole folder: refuse one that holds anything else (a run folder)."""
    if not out.exists():
        return
    if not out.is_dir():
        raise NotADirectoryError(f"cannot evaluate into {out}: it is a file, not a folder")
    foreign = sorted(p.name for p in out.iterdir()
                     if p.name not in EVAL_FILES and not (p.name.startswith(".") and p.name.endswith(".tmp")))
    if foreign:
        raise ValueError(f"cannot evaluate into {out}: it holds {', '.join(foreign[:3])}"
                         f"{f' and {len(foreign) - 3} more' if len(foreign) > 3 else ''}, which an evaluation "
                         f"did not write, and an evaluation replaces its whole folder; choose another one")


def evaluate_policy(policy: Any, demos, out_dir: str | Path, world: Optional[str] = None, episodes: int = 100,
                    coefficients: Coefficients = None, *, train_world: Optional[str] = None,
                    sim_config=None, label: str = "policy", seed: int = GENERALIZATION_SEED,
                    scenarios: bool = True, figures: bool = True, verbose: bool = True,
                    threads: Optional[int] = 1, coefficients_source: Optional[str] = None,
                    extra: Optional[Mapping] = None, routes: Optional[int] = None,
                    routes_world: str = "expert_hall", suite: Optional[str] = None,
                    suite_size: Optional[int] = None) -> dict:
    """Evaluate ``policy`` (obs (N, 24) -> actor-space actions (N, 2), or an Actor) against
    ``demos`` (a folder or a list of :class:`~expertnav.method.demos.schema.Demo`); write the files listed in
    :mod:`expertnav.experiments.evaluate` into ``out_dir`` and return the summary dict (``table4``, ``table5`` with
    ``policy`` / ``expert`` aggregates, ``scenarios``, ``generalization``, ``files``).

    The files are computed into a temp folder next to ``out_dir`` that replaces it at the end, so
    ``out_dir`` holds one whole evaluation or none, never a mix of two (an error or a kill midway
    leaves the previous one); a folder that holds other files than :data:`EVAL_FILES` is refused.

    ``world``: the generalization world (default :func:`default_generalization_world` of
    ``train_world``). ``coefficients``: of the expert-feature reward used for r_ep, a mapping or a
    coefficients file (default: Table 3); ``coefficients_source`` says where a mapping came from
    (default 'given'). ``sim_config``: a SimConfig or its dict (the run's ``env.sim``; max_steps is
    fixed at 500). ``episodes``: generalization pairs (>= 1). ``suite``: also a suite of
    :mod:`expertnav.experiments.evaluate.buildings` ('buildings': held-out generated floors,
    ``suite_size`` of them, default 200; 'buildings_planned': the same under the global plan) into
    ``NAME.json`` and ``NAME.png``. ``threads``: torch threads while
    evaluating (None: leave as is). ``extra``: more keys for the summary (evaluate_run's
    ``checkpoint``). A world that does not load, ``episodes`` < 1, no demo file that Table 5 can
    replay or a refused ``out_dir`` raise before anything is computed or written.
    """
    coefficients, source = resolve_coefficients(coefficients, coefficients_source)
    with _torch_threads(threads):
        return _evaluate_policy(policy, demos, out_dir, world, episodes, coefficients, source, train_world,
                                sim_config, label, seed, scenarios, figures, verbose, dict(extra or {}),
                                (routes, routes_world), (suite, suite_size))


def _evaluate_policy(policy, demos, out_dir, world, episodes, coefficients, source, train_world, sim_config, label,
                     seed, scenarios, figures, verbose, extra, routes=(None, "expert_hall"),
                     suite=(None, None)) -> dict:
    fn = as_policy(policy)
    _check_suite(*suite)
    gen_world = world or default_generalization_world(train_world)
    _check_generalization(gen_world, episodes)  # before minutes of Tables 4-5 and any file
    if routes[0]:
        _check_generalization(routes[1], routes[0])
    demos = _load_demos(demos)
    check_replayable(demos)
    out = Path(out_dir)
    _check_out_dir(out)
    with atomic_dir(out) as work:
        summary = _evaluate_into(fn, demos, work, gen_world, episodes, coefficients, source, train_world,
                                 sim_config, label, seed, scenarios, figures, routes, suite)
        summary = {"label": label, "out_dir": str(out), **summary, **extra,
                   "files": {k: str(out / Path(v).name) for k, v in summary["files"].items()}}
        summary["files"]["summary"] = str(out / "summary.json")
        _write_json(summary, work / "summary.json")  # last: reproduce's mark of a whole evaluation
    if verbose:
        print(format_summary(summary))
    return summary


def _evaluate_into(fn, demos, out: Path, gen_world, episodes, coefficients, source, train_world, sim_config, label,
                   seed, scenarios, figures, routes=(None, "expert_hall"), suite=(None, None)) -> dict:
    """Every file but summary.json into ``out``; the summary without label and out_dir."""
    files: dict[str, str] = {}
    t4 = table4(fn, demos)
    files["table4"] = str(_write_json(t4, out / "table4.json"))

    t5, runs = table5(fn, demos, coefficients=coefficients, sim_config=sim_config, coefficients_source=source)
    files["table5"] = str(_write_json(t5, out / "table5.json"))
    traj = {}
    for i, (d, r) in enumerate(zip(demos, runs)):
        if r is not None:
            traj[f"policy_{i:04d}"] = r["path"].astype(np.float32)
            traj[f"expert_{i:04d}"] = expert_positions(d).astype(np.float32)
    files["trajectories"] = str(atomic_write(out / "trajectories.npz", lambda f: np.savez_compressed(f, **traj),
                                             binary=True, mode=new_file_mode()))

    scen = evaluate_scenarios(fn, sim_config=sim_config, coefficients=coefficients) if scenarios else []
    scen_public = [{k: v for k, v in s.items() if not k.startswith("_")} for s in scen]
    files["scenarios"] = str(_write_json(scen_public, out / "scenarios.json"))

    gen = generalization(fn, gen_world, episodes=episodes, seed=seed, sim_config=sim_config)
    gen["train_world"] = train_world
    files["generalization"] = str(_write_json(gen, out / "generalization.json"))

    if figures:
        files["fig4"] = str(plot_fig4(t5["episodes"], runs, demos, out / "fig4_trajectories.png", label=label))
        files["fig5"] = str(plot_fig5(scen, out / "fig5_scenarios.png", label=label))
    summary = {"table4": t4, "table5": {k: v for k, v in t5.items() if k != "episodes"},
               "scenarios": scen_public, "generalization": gen, "files": files}
    if routes[0]:
        from expertnav.experiments.routes import evaluate_routes

        res = evaluate_routes(fn, routes[1], n=routes[0], sim_config=_sim_config(sim_config), out_dir=out,
                              figure=figures, verbose=False)
        files["routes"] = str(out / "routes.json")
        if figures:
            files["routes_png"] = str(out / "routes.png")
        summary["routes"] = {"world": res["world"], "routes": res["routes"],
                             **{name: {k: v for k, v in c.items() if k != "per_route"}
                                for name, c in res["controllers"].items()}}
    if suite[0]:
        from expertnav.experiments.evaluate.buildings import SUITE_SIZE, evaluate_buildings

        name = suite[0]
        res = evaluate_buildings(fn, n=suite[1] or SUITE_SIZE, sim_config=sim_config, out_dir=out, figure=figures,
                                 progress=True, planned=name == "buildings_planned")
        files[name] = str(out / f"{name}.json")
        if figures:
            files[f"{name}_png"] = str(out / f"{name}.png")
        summary[name] = {k: v for k, v in res.items() if k not in ("episodes_detail", "figure")}
    return summary


def _check_suite(name: Optional[str], size: Optional[int]) -> None:
    """Refuse an unknown suite name or a size below 1 before minutes of Tables 4-5."""
    from expertnav.experiments.evaluate.buildings import SUITES

    if name is not None and name not in SUITES:
        raise ValueError(f"suite: expected one of {list(SUITES)}, got {name!r}")
    if size is not None and (isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 1):
        raise ValueError(f"suite size must be a whole number >= 1, got {size!r}")


def evaluate_run(run_dir: str | Path, demos, world: Optional[str] = None, episodes: int = 100,
                 policy: Any = None, out_dir: Optional[str | Path] = None,
                 coefficients: Coefficients = None, **kw) -> dict:
    """Evaluate a run folder's policy (``RUN_DIR/checkpoints/latest.pt``) into ``RUN_DIR/eval/``.

    ``policy``: evaluate this callable instead of the checkpoint's actor (the run's config still
    gives the simulator settings, the training world and the coefficients when it has them).
    ``coefficients``: the expert-feature coefficients for r_ep, a mapping or a coefficients file
    (`expertnav evaluate --coefficients FILE`); default the checkpoint's, else Table 3. Pass the
    same ones to every method of a comparison (a baseline's checkpoint has none, an 'ours' run's
    has its own fit). Other keywords go to :func:`evaluate_policy`.
    """
    run_dir = Path(run_dir)
    meta: dict = {}
    if policy is None:
        policy, meta = load_policy(run_dir)
    else:
        try:
            from expertnav.core.checkpoint import load_checkpoint

            ck = load_checkpoint(run_dir)
            meta = {"config": ck.get("config"),
                    "method": ck.get("method") or {"coefficients": ck.get("coefficients")}}
        except (FileNotFoundError, ValueError):
            meta = {}
    config = meta.get("config") or stored_config(run_dir) or {}
    env = config.get("env") or {}
    kw.setdefault("train_world", env.get("world"))
    kw.setdefault("sim_config", env.get("sim"))
    kw.setdefault("label", run_dir.name)
    stored = (meta.get("method") or {}).get("coefficients")
    if coefficients is None and stored is not None:
        coefficients = stored
        kw.setdefault("coefficients_source", "checkpoint")
    checkpoint = {k: meta.get(k) for k in ("path", "step", "updates") if k in meta}
    return evaluate_policy(policy, demos, out_dir or run_dir / "eval", world=world, episodes=episodes,
                           coefficients=coefficients, extra={"checkpoint": checkpoint}, **kw)
