"""``expertnav demos collect``: record scripted-expert demonstrations between random start/goal pairs.

Trajectory k (attempt a) resets the one-env simulator with ``world_seed = seed * 100000 + a``,
which fixes the movers' layout, the start pose, the goal (drawn at the world's
``spawn.goal_distance``, [1.5, 3.5] m in expert_hall) and the lidar noise; the expert's own noise
is seeded from the same number. So a folder is deterministic for a seed, and each file's header
seed reproduces its episode (``BatchSim.reset(seeds=[world_seed])``). Only trajectories that
reach the goal are written (``demo_0000.json``, ...); collisions and timeouts are dropped and
counted. With ``world='generated'`` (or a world file with ``generated: {per_reset: true}``) every
attempt is on a new generated floor, drawn from the reset's seed (floor seeds below
``EVAL_FLOOR_SEED0``: never one of the buildings suite's), the expert plans on that floor, and
each file's ``meta.floor_seed`` names it. A folder that already holds ``*.json`` files is refused
unless ``overwrite``, and then only an earlier scripted collection's ``demo_0000.json`` .. ``demo_{n-1}`` may be replaced (each
file's ``source`` is read): collect never destroys a teleop demo nor mixes two sets, not even when
it is cut short (the earlier set's files it had not yet replaced are then removed).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Optional

import numpy as np

from expertnav.method.demos.io import write_demo
from expertnav.method.demos.record import Recorder
from expertnav.method.demos.scripted import ExpertParams, MapCache, ScriptedExpert
from expertnav.core.sim import BatchSim
from expertnav.core.worlds import load_world

#: The paper's human expert (Table 5 "Expert" column; 160 files, 6448 samples in section 5.2).
PAPER_EXPERT = {"files": 160, "samples": 6448, "mean_v": 0.59, "mean_abs_w": 0.52}
SEED_STRIDE = 100_000


def demo_name(i: int) -> str:
    """File name of the i-th demonstration of a folder."""
    return f"demo_{i:04d}.json"


def _names(names: list[str]) -> str:
    return ", ".join(names[:3]) + (", ..." if len(names) > 3 else "")


#: Files in a demo folder that describe its set: the fitted coefficients, the non-linear model and
#: reproduce's marker of a finished collection (``expertnav.experiments.reproduce.ensure_demos``). An overwrite removes them, so that
#: neither stale coefficients nor another set's settings outlive the files they were made from.
DERIVED = ("coefficients.yaml", "nonlinear.yaml", "collected.yaml")


def file_source(path: Path) -> str | None:
    """The ``source`` field of a demonstration file, or None where the file cannot be read as one."""
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    src = d.get("source") if isinstance(d, dict) else None
    return src if isinstance(src, str) else None


def check_out(out: Path, n: int, overwrite: bool = False) -> list[str]:
    """Refuse an ``out`` where collecting ``n`` files would replace demonstrations without
    ``overwrite``, replace any that is not the scripted expert's, or leave others beside the new
    ones (see :func:`collect`). Returns the names of the earlier files this run replaces."""
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"{out} exists and is not a folder")
    held = sorted(p.name for p in out.glob("*.json") if p.is_file()) if out.exists() else []
    if not held:
        return []
    mine = {demo_name(i) for i in range(n)}
    kept = [name for name in held if name not in mine]  # what this run would not replace
    sources = {} if kept else {name: file_source(out / name) for name in held}
    foreign = [f"{name} ({'unreadable' if src is None else f'source {src!r}'})"
               for name, src in sources.items() if src != "scripted"]
    if overwrite and not kept and not foreign:
        return held
    head = f"{out} already holds {len(held)} demonstration file(s) ({_names(held)})"
    if kept:
        hint = "collect into a new folder" if not overwrite else (
            f"{len(kept)} of them ({_names(kept)}) would stay beside the new files and two sets would mix; "
            "collect into a new folder or remove them")
    elif foreign:
        hint = (f"not the scripted expert's: {_names(foreign)}; --overwrite replaces only an earlier scripted "
                "collection, never a teleop or bag demo; collect into a new folder")
    else:
        hint = "collect into a new folder, or pass --overwrite to replace this earlier scripted collection"
    raise FileExistsError(f"{head}; {hint}")


def _drop_unreplaced(out: Path, replaced: list[str], written: int, n: int) -> None:
    """After a cut run: remove the earlier collection's files this run did not reach (``demo_k``,
    ``written <= k < n``), so the folder holds only this run's files and never a mix of two sets."""
    old = set(replaced)
    for k in range(written, n):
        if demo_name(k) in old:
            (out / demo_name(k)).unlink(missing_ok=True)


def collect(expert: str = "scripted", world: str = "expert_hall", n: int = 160, seed: int = 0,
            out: str | Path = "demos", params: Optional[ExpertParams] = None, progress: bool = True,
            max_attempts: Optional[int] = None, verbose: bool = True, overwrite: bool = False) -> dict:
    """Write ``n`` (>= 1) kept trajectories of the scripted expert to ``out`` and return the stats:
    files, samples, mean_len (samples per file), mean_v (m/s), mean_abs_w (rad/s), sd_v, sd_abs_w,
    dropped (with ``drop_reasons``), attempts, seconds, paper (the paper's numbers), paths.

    The arguments, the world and ``out`` are checked before anything is created. ``out`` must hold
    no demonstration files (``*.json``, what ``load_demo_dir`` loads): a human's teleop demos
    have the same names (``demo_0000.json``, ...), so collecting into their folder is refused
    rather than replacing them. ``overwrite=True`` (``--overwrite``) replaces ``demo_0000.json``
    .. ``demo_{n-1}`` of an earlier scripted run; a file there whose ``source`` is not
    ``scripted`` (a teleop or bag demo, an unreadable file) and any file this run would not
    replace (a bigger run's, any other ``*.json``) are refused even so, before anything is
    written. A run cut short (an error, Ctrl-C) removes the earlier run's files it had not yet
    replaced: the folder then holds this run's first files only, never a mix of two sets. An
    overwrite also removes the files derived from the earlier set (:data:`DERIVED`: its
    ``coefficients.yaml`` and ``nonlinear.yaml``, fitted from it, and reproduce's ``collected.yaml``); fit again afterwards.
    """
    if expert != "scripted":
        raise ValueError(f"unknown expert {expert!r}; only 'scripted' is available (humans use 'demos teleop')")
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    out = Path(out)
    t0 = time.perf_counter()
    w = load_world(world)
    replaced = check_out(out, n, overwrite)
    for derived in DERIVED if replaced else ():  # they describe the set being replaced
        (out / derived).unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    sim = BatchSim(w, num_envs=1)
    drv = ScriptedExpert(w, params, cache=MapCache())
    max_attempts = max_attempts if max_attempts is not None else 3 * n + 20
    rec: Optional[Recorder] = None
    paths: list[Path] = []
    reasons = {"collision": 0, "timeout": 0, "no_path": 0}
    vs, ws = [], []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n, desc=f"demos {w.name}", unit="traj", leave=False)
    attempt = 0
    try:
        while len(paths) < n:
            if attempt >= max_attempts:
                raise RuntimeError(f"only {len(paths)} of {n} trajectories reached the goal in {attempt} attempts "
                                   f"(dropped: {reasons})")
            ws_seed = seed * SEED_STRIDE + attempt
            attempt += 1
            sim.reset(seeds=[ws_seed])
            if rec is None:
                rec = Recorder(sim, source="scripted", world=str(world), world_seed=ws_seed)
            else:
                rec.begin(ws_seed)
            noise_seed = int(np.random.SeedSequence([ws_seed, 1]).generate_state(1)[0])
            drv.world = sim.floor(0) or w  # 'generated': plan on the floor this reset drew
            if not drv.reset(rec.start, rec.goal, sim.layout(0), seed=noise_seed):
                reasons["no_path"] += 1
                continue
            while rec.outcome is None:
                rec.step(drv.act(rec.state()))
            if rec.outcome != "goal":
                reasons[rec.outcome] += 1
                continue
            meta = {"expert": "scripted", "params": vars(drv.p).copy()}
            if sim.floor(0) is not None:
                meta["floor_seed"] = int(sim.floors.seed[0])  # generate_building(floor_seed) is its floor
            demo = rec.demo(meta=meta)
            a = rec.arrays()
            vs.append(a["v"])
            ws.append(np.abs(a["w"]))
            paths.append(write_demo(demo, out / demo_name(len(paths))))
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        _drop_unreplaced(out, replaced, len(paths), n)
    v = np.concatenate(vs) if vs else np.zeros(0)
    aw = np.concatenate(ws) if ws else np.zeros(0)
    samples = int(v.size)
    stats = {
        "files": len(paths), "samples": samples, "mean_len": samples / max(len(paths), 1),
        "mean_v": float(v.mean()) if samples else 0.0, "sd_v": float(v.std()) if samples else 0.0,
        "mean_abs_w": float(aw.mean()) if samples else 0.0, "sd_abs_w": float(aw.std()) if samples else 0.0,
        "dropped": sum(reasons.values()), "drop_reasons": reasons, "attempts": attempt,
        "seconds": time.perf_counter() - t0, "paper": dict(PAPER_EXPERT), "out": str(out),
        "paths": [str(p) for p in paths],
    }
    if verbose:
        print(format_stats(stats))
    return stats


def format_stats(s: dict) -> str:
    """The summary printed by :func:`collect`: ours next to the paper's human expert."""
    p = s["paper"]
    r = s["drop_reasons"]
    return "\n".join([
        f"wrote {s['files']} files to {s['out']} in {s['seconds']:.1f} s "
        f"(dropped {s['dropped']} of {s['attempts']} attempts: {r['collision']} collision, "
        f"{r['timeout']} timeout, {r['no_path']} no path)",
        f"{'':12s}{'ours':>10s}{'paper':>10s}",
        f"{'files':12s}{s['files']:>10d}{p['files']:>10d}",
        f"{'samples':12s}{s['samples']:>10d}{p['samples']:>10d}",
        f"{'mean length':12s}{s['mean_len']:>10.1f}{p['samples'] / p['files']:>10.1f}",
        f"{'mean v':12s}{s['mean_v']:>10.3f}{p['mean_v']:>10.2f}   m/s (S.D. {s['sd_v']:.2f}; paper 0.31)",
        f"{'mean |w|':12s}{s['mean_abs_w']:>10.3f}{p['mean_abs_w']:>10.2f}   rad/s "
        f"(S.D. {s['sd_abs_w']:.2f}; paper 0.32)",
    ])
