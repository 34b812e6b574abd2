"""`expertnav reproduce`: the paper's whole comparison, locally or on a Ray cluster.

DIR/demos/                      scripted demonstrations + coefficients.yaml (+ nonlinear.yaml; see :func:`ensure_demos`)
DIR/runs/<method>/seed_<s>/     one training run each (resumed if interrupted, skipped if done)
DIR/command.txt                 the command line(s) that started and continued the job, one a line
DIR/report.md                   the paper's claims' verdicts, Tables 4-5 and Q saturation (mean, 95% CI over
                                seeds) beside the paper's, figures

Re-running a job continues it, and never passes off other work as its own: a finished run whose
config differs from the one asked for (another seed, budget or demo set) is refused, naming the
keys, rather than reported; a run whose evaluation was cut short is evaluated again.
"""

from __future__ import annotations

import io
import re
import shlex
import shutil
import tarfile
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Optional

from expertnav.core.agents.threads import cores
from expertnav.core.config import deep_update, from_dict, to_dict
from expertnav.method.config import Config, load_config
from expertnav.experiments.paper import DDPG_METHODS, METHODS

CONFIG_DIR = Path(__file__).parents[1] / "configs"
QUICK = {"budget": 3000, "seeds": 1, "demos": 24, "eval_episodes": 20}
#: the training recipes under every method's config: ours (measured departures) and the paper's
RECIPES = {"default": "recipe.yaml", "paper": "paper.yaml"}


def _method_data(path: Path, recipe: str) -> dict:
    """A method config file's mapping on ``recipe``'s file (:data:`RECIPES`) in place of its ``base:``."""
    from expertnav.core.config import ConfigError, deep_update, read_config_yaml, read_yaml

    if recipe not in RECIPES:
        raise ValueError(f"unknown recipe {recipe!r}; expected one of {sorted(RECIPES)}")
    data = read_yaml(path)
    if data.pop("base", None) != RECIPES["default"]:
        raise ConfigError(f"{path}: base: expected {RECIPES['default']}, the recipe that --recipe replaces")
    return deep_update(read_config_yaml(CONFIG_DIR / RECIPES[recipe]), data)


def method_config(method: str, demos: Path, budget: Optional[int], seed: int, eval_episodes: int,
                  quick: bool = False, recipe: str = "default") -> Config:
    """The packaged config of ``method`` on ``recipe`` (:data:`RECIPES`) pointed at this
    comparison's demos, coefficients and non-linear model."""
    table = {**METHODS, **DDPG_METHODS}
    if method not in table:
        raise ValueError(f"unknown method {method!r}; expected one of {sorted(table)}")
    over: dict = {"train": {"seed": seed, "eval_episodes": eval_episodes}}
    if budget is not None:
        over["train"]["steps"] = budget
    if quick:
        over["train"].update(warmup_steps=500, log_every=500, checkpoint_every=1000, eval_every=1500)
        over["buffer"] = {"capacity": 100_000}
    path = CONFIG_DIR / table[method][1]
    cfg = from_dict(Config, deep_update(_method_data(path, recipe), over), where=f"{path}:")
    cfg.reward.coefficients = str(demos / "coefficients.yaml") if cfg.reward.name == "expert" else None
    if cfg.reward.name == "expert_nonlinear":
        cfg.reward.model = str(demos / NONLINEAR)
    if cfg.buffer.e_batch > 0:
        cfg.buffer.demos = str(demos)
    return cfg


COLLECTING, COLLECTED = "collecting.yaml", "collected.yaml"  #: ensure_demos' markers in the demo folder
NONLINEAR = "nonlinear.yaml"  #: the non-linear model in the demo folder, fitted beside coefficients.yaml


def needs_model(methods: list[str]) -> bool:
    """Whether any of ``methods`` (keys of the method tables) rewards with the non-linear model."""
    table = {**METHODS, **DDPG_METHODS}
    return any(load_config(CONFIG_DIR / table[m][1]).reward.name == "expert_nonlinear" for m in methods if m in table)


def ensure_demos(demos: Path, n: int, seed: int = 0, nonlinear: bool = False) -> Path:
    """Collect ``n`` scripted demonstrations (expert_hall, ``seed``) and fit the coefficients (and,
    with ``nonlinear``, the non-linear model, ``nonlinear.yaml``, from the same files), unless the
    folder has them.

    ``collecting.yaml`` marks a collection under way, ``collected.yaml`` a finished one (with its
    settings): a collection cut short is collected again (the same files: a seed fixes them), and
    a finished one with other settings is refused rather than used. A folder of demonstrations
    with neither marker was supplied by the user (teleop, rosbag): it is used as it is."""
    import yaml

    from expertnav.method.demos.collect import collect
    from expertnav.method.demos.io import atomic_write_text
    from expertnav.method.features import fit_dir, write_coefficients
    from expertnav.method.nonlinear import fit_dir_nonlinear, format_fit, save_model

    want = {"expert": "scripted", "world": "expert_hall", "n": int(n), "seed": int(seed)}
    done, started = demos / COLLECTED, demos / COLLECTING
    coeff = demos / "coefficients.yaml"
    if done.exists():
        have = yaml.safe_load(done.read_text()) or {}
        if have != want:
            raise ValueError(f"{demos} holds demonstrations collected with {have}, this job needs {want}; "
                             f"use another --out (a --quick job and a full one each need their own)")
    elif started.exists() or not any(demos.glob("*.json")):
        atomic_write_text(started, yaml.safe_dump(want))
        coeff.unlink(missing_ok=True)  # fitted on a part of the set
        (demos / NONLINEAR).unlink(missing_ok=True)
        # overwrite: a cut collection's files are this one's own names (the same seed writes them again)
        collect(expert="scripted", world="expert_hall", n=n, seed=seed, out=demos, overwrite=True)
        atomic_write_text(done, yaml.safe_dump(want))
        started.unlink()
    if not coeff.exists():
        write_coefficients(fit_dir(demos), coeff)
    if nonlinear and not (demos / NONLINEAR).exists():
        model = fit_dir_nonlinear(demos)
        print(format_fit(model.info))
        save_model(model, demos / NONLINEAR)
    return demos


def evaluated(run: Path) -> bool:
    """Whether ``run`` has a whole evaluation (``eval/summary.json`` is written last)."""
    return (run / "eval" / "summary.json").exists()


def _check_same_run(run: Path, cfg: Config) -> None:
    """Refuse a finished ``run`` trained with another config than ``cfg`` (device aside)."""
    from expertnav.core.config import ConfigError
    from expertnav.core.rundir import changed_keys, stored_config

    stored, wanted = stored_config(run), to_dict(cfg)
    differ = "" if stored is None else changed_keys(stored, wanted, ("agent.device",) + _relative_alike(stored, wanted))
    if differ:
        raise ConfigError(f"{run} holds a finished run whose config differs from this job's in {differ}; "
                          f"use another --out ({_extend_hint(run)})")


PATH_KEYS = ("buffer.demos", "reward.coefficients", "reward.model")  #: the comparison's own files in a run's config


def _relative_alike(stored: dict, wanted: dict) -> tuple[str, ...]:
    """The keys of :data:`PATH_KEYS` where a run of an earlier version (which kept a relative
    ``--out`` relative) stored a relative path that names, from here, the absolute one wanted."""
    alike = []
    for key in PATH_KEYS:
        section, name = key.split(".")
        have, want = (stored.get(section) or {}).get(name), (wanted.get(section) or {}).get(name)
        if isinstance(have, str) and isinstance(want, str) and not Path(have).is_absolute() \
                and Path(have).absolute() == Path(want):
            alike.append(key)
    return tuple(alike)


def _extend_hint(run: Path) -> str:
    if (run / "checkpoints" / "state.pt").exists():
        return f"or extend that run with `expertnav train --out {run} --resume --steps N`"
    return ("that run cannot be extended: it has no resume state, checkpoints/state.pt, as a run gathered "
            "from a Ray node without the shared folders")


def run_one(cfg_dict: dict, run_dir: str, demos: str, progress: bool = False,
            max_threads: Optional[int] = None) -> dict:
    """Train (or resume, or skip when done) one run, then evaluate it. Safe in a subprocess.
    ``max_threads``: the CPUs the run was given, a cap on ``agent.parallel_threads`` (the results
    and the stored config stay as they are; concurrent runs on more threads than cores run ~10x slower)."""
    import json

    from expertnav.experiments.evaluate import evaluate_run
    from expertnav.method.training import train

    run = Path(run_dir)
    cfg = from_dict(Config, cfg_dict)
    if (run / "done.json").exists():
        _check_same_run(run, cfg)
        summary = json.loads((run / "done.json").read_text())
    else:
        summary = train(cfg, run, resume=(run / "checkpoints" / "state.pt").exists(), progress=progress,
                        max_threads=max_threads)
    if not evaluated(run):
        # every method's r_ep uses the same (fitted) coefficients, so the columns compare; the file
        # itself is passed so that table5.json names it as their source
        coeff = Path(demos) / "coefficients.yaml"
        evaluate_run(run, demos=demos, episodes=cfg.train.eval_episodes, coefficients=coeff if coeff.exists() else None)
    return summary


# ------------------------------------------------------------------ Ray backend
def _pack(folder: Path, skip: tuple[str, ...] = ()) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        for p in sorted(folder.rglob("*")):
            if p.is_file() and not any(s in p.parts for s in skip):
                tar.add(p, arcname=str(p.relative_to(folder)))
    return buf.getvalue()


def _unpack(data: bytes, folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
        tar.extractall(folder, filter="data")


def _ray_task(cfg_dict: dict, run_dir: str, demos_dir: str, demos_tar: bytes,
              cpus: int = 1) -> tuple[dict, Optional[bytes]]:
    """Runs on a Ray worker, on the ``cpus`` CPUs the task was given. Where the driver's folders
    are visible (a shared file system) it trains in place and returns no folder; elsewhere (another
    node) it trains in a scratch folder, removed however the task ends, and returns the run folder
    (without the bulky resume state) so that the driver gathers every result into DIR."""
    if Path(demos_dir).exists():
        return run_one(cfg_dict, run_dir, demos_dir, max_threads=cpus), None
    scratch = Path(tempfile.mkdtemp(prefix="expertnav_"))
    try:
        return _run_in_scratch(cfg_dict, run_dir, demos_dir, demos_tar, cpus, scratch)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _run_in_scratch(cfg_dict: dict, run_dir: str, demos_dir: str, demos_tar: bytes, cpus: int,
                    scratch: Path) -> tuple[dict, bytes]:
    """Train and evaluate in ``scratch``, then name the driver's folders again in what the run
    stores (see :func:`_restore_paths`); the packed run folder."""
    demos, run = scratch / "demos", scratch / "run"
    _unpack(demos_tar, demos)
    cfg_dict = {**cfg_dict, "reward": {**cfg_dict["reward"]}, "buffer": {**cfg_dict["buffer"]}}
    if cfg_dict["reward"].get("coefficients"):
        cfg_dict["reward"]["coefficients"] = str(demos / "coefficients.yaml")
    if cfg_dict["reward"].get("model"):
        cfg_dict["reward"]["model"] = str(demos / NONLINEAR)
    if cfg_dict["buffer"].get("demos"):
        cfg_dict["buffer"]["demos"] = str(demos)
    summary = run_one(cfg_dict, str(run), str(demos), max_threads=cpus)
    _restore_paths(run, {str(demos): demos_dir, str(run): run_dir})
    return summary, _pack(run, skip=("state.pt",))


def _restore_paths(run: Path, moved: dict[str, str]) -> None:
    """Replace the scratch paths of ``moved`` (scratch -> driver's) in ``config.yaml``, the policy
    checkpoints' config and the evaluation's JSON files, so that the gathered run's stored config
    is the one the job asked for (a re-run accepts it, :func:`_check_same_run`) and every file
    names folders that exist on the driver."""
    import json

    import yaml

    from expertnav.core.checkpoint import atomic_torch_save, torch_load
    from expertnav.method.demos.io import atomic_write_text

    cfg = run / "config.yaml"
    if cfg.is_file():
        atomic_write_text(cfg, yaml.safe_dump(_renamed(yaml.safe_load(cfg.read_text()), moved), sort_keys=False))
    for ck in sorted((run / "checkpoints").glob("*.pt")):
        if ck.name != "state.pt":  # not sent back
            data = torch_load(ck)
            data["config"] = _renamed(data.get("config"), moved)
            atomic_torch_save(data, ck)
    for js in sorted((run / "eval").glob("*.json")):  # out_dir, the files, the coefficients' source
        atomic_write_text(js, json.dumps(_renamed(json.loads(js.read_text()), moved), indent=2) + "\n")


def _renamed(obj, moved: dict[str, str]):
    """``obj`` with each key of ``moved`` replaced by its value in every string inside (scratch
    folders are unique mkdtemp names, so a plain replace is safe)."""
    if isinstance(obj, dict):
        return {k: _renamed(v, moved) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_renamed(v, moved) for v in obj]
    if isinstance(obj, str):
        for old, new in moved.items():
            obj = obj.replace(old, new)
    return obj


def _check_reachable(address: Optional[str], timeout: float = 10.0) -> None:
    """Refuse a ``HOST:PORT`` (or ``ray://HOST:PORT``) where nothing answers, which ``ray.init``
    would retry every 30 s without end; no address, ``auto`` and ``local`` are Ray's to resolve."""
    import socket

    if not address or address in ("auto", "local"):
        return
    host, _, port = address.split("://", 1)[-1].rpartition(":")
    if not host or not port.isdigit():
        return  # not HOST:PORT: Ray's own error says what it expects
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as e:
        raise ConnectionError(f"no Ray cluster answers at --ray-address {address} "
                              f"({e.strerror or type(e).__name__}); start one there with `ray start --head`, "
                              f"or leave --ray-address out for a local one") from None


def _ray_connect(address: Optional[str], cpus: int) -> None:
    """Connect to the cluster at ``address``; without one, start a private instance of ``cpus`` CPUs
    bound to loopback (``address="local"``: not the cluster that ``RAY_ADDRESS`` or a running
    ``ray start`` names, which plain ``ray.init()`` would join, refusing ``num_cpus``)."""
    import ray

    if address:
        ray.init(address=address, ignore_reinit_error=True)
    else:
        ray.init(address="local", num_cpus=cpus, include_dashboard=False, ignore_reinit_error=True,
                 _node_ip_address="127.0.0.1")


def _share(jobs: int, workers: Optional[int]) -> tuple[int, int]:
    """(runs at once, CPUs each) on this machine: ``workers`` runs (default one per core, at most one
    per job) sharing the cores this process may use (its affinity, not the machine's count)."""
    n = workers or max(1, min(jobs, cores()))
    return n, max(1, cores() // n)


FAILED = "failed.log"  #: in a run folder: the traceback of the Ray task that last failed on it


def _failure(run: Path, e: Exception) -> str:
    """A failed task's error and the line that raised it, for the sweep's message; its whole
    traceback (a RayTaskError's text holds the worker's) goes to ``RUN/failed.log``."""
    text = re.sub(r"\x1b\[[0-9;]*m", "", str(e)).strip() or type(e).__name__  # without Ray's terminal colours
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    frames = [line for line in lines if line.startswith("File ")]
    run.mkdir(parents=True, exist_ok=True)
    (run / FAILED).write_text(text + "\n")
    return f"{run}: {lines[-1]}" + (f" ({frames[-1]})" if frames else "") + f"; traceback in {run / FAILED}"


def _run_ray(jobs: list[tuple[dict, Path]], demos: Path, address: Optional[str],
             workers: Optional[int] = None) -> list[dict]:
    """Run ``jobs`` as Ray tasks, at most ``workers`` at once: on a private instance each task gets
    its share of this machine's cores (see :func:`_share`), on a cluster one CPU."""
    import ray

    n, cpus = (workers or len(jobs), 1) if address else _share(len(jobs), workers)
    _ray_connect(address, n * cpus)
    try:
        task = ray.remote(num_cpus=cpus)(_ray_task)
        demos_ref = ray.put(_pack(demos))
        queue, pending = list(jobs), {}
        out, failed = [], []
        while queue or pending:  # gather each run as it ends: a failed or interrupted sweep keeps the finished ones
            while queue and len(pending) < n:
                cfg, run = queue.pop(0)
                pending[task.remote(cfg, str(run), str(demos), demos_ref, cpus)] = run
            (ref,), _ = ray.wait(list(pending), num_returns=1)
            run = pending.pop(ref)
            try:
                summary, data = ray.get(ref)
            except Exception as e:  # ray.exceptions.RayTaskError and the like
                failed.append(_failure(run, e))
                continue
            if data is not None:  # trained elsewhere; in place, the run is there already
                _unpack(data, run)
            (run / FAILED).unlink(missing_ok=True)  # an earlier try's
            out.append(summary)
        if failed:
            raise RuntimeError(f"{len(failed)} of {len(jobs)} Ray runs failed (the others are gathered; re-run to "
                               f"retry them): " + "; ".join(failed))
        return out
    finally:
        ray.shutdown()


def _baselines(out: Path, demos: Path, steps: int, eval_episodes: int, peer: bool) -> None:
    """The go-to-goal controller on the same pairs, and (``peer``) SB3's TD3 on the same budget."""
    import json

    from expertnav.core.controllers import go_to_goal
    from expertnav.method.features import load_coefficients
    from expertnav.core.rollout import rollout_pairs

    gtg = out / "go_to_goal.json"
    if not gtg.exists():
        res = rollout_pairs(go_to_goal, "training_arena", episodes=eval_episodes, goal_distance=(1.5, 6.0))
        res.pop("end")
        gtg.write_text(json.dumps(res, indent=2))
    if peer and not (out / "sb3_peer" / "result.json").exists():
        from expertnav.experiments.sb3_peer import run_sb3_peer

        run_sb3_peer(out / "sb3_peer", steps, demos, eval_episodes=eval_episodes,
                     coefficients=load_coefficients(demos / "coefficients.yaml"), progress=True)


def _end_with_parent() -> None:
    """In a local worker: end with the parent process (Linux), so that a killed ``reproduce``
    leaves no worker training on, unseen, into its folders."""
    import ctypes
    import signal

    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: workers outlive a killed parent, as before
        pass


# ------------------------------------------------------------------ the command
BACKENDS = ("local", "ray")


def _check_backend(backend: str) -> None:
    """Refuse an unknown backend, or Ray where it is not installed, before any work."""
    import importlib.util

    if backend not in BACKENDS:
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    if backend == "ray" and importlib.util.find_spec("ray") is None:
        raise ValueError("--backend ray needs Ray, which is not installed: pip install 'expertnav[cluster]' "
                         "(or pip install 'ray>=2.9'), or use --backend local")


def command_line(out: str | Path, seeds: int = 3, budget: Optional[int] = None, backend: str = "local",
                 quick: bool = False, ray_address: Optional[str] = None, ddpg: bool = False,
                 methods: Optional[list[str]] = None, workers: Optional[int] = None, peer: bool = False,
                 recipe: str = "default") -> str:
    """The `expertnav reproduce` line of :func:`reproduce`'s arguments (options left at their
    defaults left out); ``methods``, which the command has no option for, follow as a comment."""
    args = ["expertnav", "reproduce", "--out", str(out), "--seeds", str(seeds)]
    args += ["--budget", str(budget)] if budget is not None else []
    args += ["--backend", backend] if backend != "local" else []
    args += ["--ray-address", ray_address] if ray_address else []
    args += ["--workers", str(workers)] if workers is not None else []
    args += ["--recipe", recipe] if recipe != "default" else []
    args += [flag for flag, on in (("--ddpg", ddpg), ("--peer", peer), ("--quick", quick)) if on]
    line = shlex.join(args)
    return line + (f"  # methods={list(methods)} (reproduce() from Python)" if methods else "")


def record_command(out: Path, line: str) -> Path:
    """Add ``line`` to ``DIR/command.txt`` unless it is there: a job continued by the same command
    keeps one line, one continued by another (more seeds, --peer) keeps both, the first first."""
    from expertnav.experiments.report import COMMAND
    from expertnav.method.demos.io import atomic_write_text

    path = Path(out) / COMMAND
    lines = path.read_text().splitlines() if path.exists() else []
    if line not in lines:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(path, "".join(x + "\n" for x in lines + [line]))
    return path


def reproduce(out: str | Path, seeds: int = 3, budget: Optional[int] = None, backend: str = "local",
              quick: bool = False, ray_address: Optional[str] = None, ddpg: bool = False,
              methods: Optional[list[str]] = None, workers: Optional[int] = None, peer: bool = False,
              recipe: str = "default", command: Optional[str] = None) -> Path:
    """Collect/fit, train every method x seed on ``recipe`` (:data:`RECIPES`: 'default' is
    recipe.yaml, 'paper' paper.yaml), evaluate, and write DIR/report.md. ``command``: the command
    line that asked for it, for DIR/command.txt and the report (default: :func:`command_line`)."""
    from expertnav.experiments.report import write_report

    command = command or command_line(out, seeds, budget, backend, quick, ray_address, ddpg, methods, workers,
                                      peer, recipe)

    _check_backend(backend)
    if recipe not in RECIPES:  # before any work
        raise ValueError(f"unknown recipe {recipe!r}; expected one of {sorted(RECIPES)}")
    if backend == "ray":
        _check_reachable(ray_address)
    out = Path(out).absolute()  # the runs' configs name the demos; a Ray worker's cwd is not ours
    eval_episodes = QUICK["eval_episodes"] if quick else 100
    if quick:
        budget = budget or QUICK["budget"]
        seeds = min(seeds, QUICK["seeds"]) if seeds else QUICK["seeds"]
    names = list(methods or METHODS) + (list(DDPG_METHODS) if ddpg else [])
    demos = ensure_demos(out / "demos", QUICK["demos"] if quick else 160, nonlinear=needs_model(names))
    jobs = []
    for m in names:
        for s in range(seeds):
            cfg = method_config(m, demos, budget, s, eval_episodes, quick=quick, recipe=recipe)
            run = out / "runs" / m / f"seed_{s}"
            if (run / "done.json").exists():  # before any work: a folder of other runs fails now, not hours later
                _check_same_run(run, cfg)
            jobs.append((to_dict(cfg), run))
    record_command(out, command)  # once the job is accepted, before any training: an interrupted job keeps it
    todo = [(c, r) for c, r in jobs if not ((r / "done.json").exists() and evaluated(r))]
    print(f"reproduce: {len(jobs)} runs ({len(jobs) - len(todo)} already finished), backend {backend}")
    if todo:
        if backend == "ray":
            _run_ray(todo, demos, ray_address, workers)
        else:
            n, cpus = _share(len(todo), workers)
            if n == 1:
                for c, r in todo:
                    run_one(c, str(r), str(demos), progress=True, max_threads=cpus)
            else:
                with ProcessPoolExecutor(max_workers=n, initializer=_end_with_parent) as pool:
                    futs = [pool.submit(run_one, c, str(r), str(demos), max_threads=cpus) for c, r in todo]
                    for f in futs:
                        f.result()
    _baselines(out, demos, budget or method_config("ours_w_buffer", demos, None, 0, eval_episodes,
                                                   recipe=recipe).train.steps,
               eval_episodes, peer)
    report = write_report(out, names, seeds, demos)
    print(f"report: {report}")
    return report
