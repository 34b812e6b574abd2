"""Shared pieces of the evaluation: policy callables, demo loading, JSON output, path distances."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any, Callable, Mapping, Optional

import numpy as np

from expertnav.core.config import SimConfig
from expertnav.core.constants import MAX_EPISODE_STEPS, PAPER_COEFFICIENTS
from expertnav.core.fileio import atomic_write, new_file_mode

PolicyFn = Callable[[np.ndarray], np.ndarray]  #: obs (N, 24) float32 -> actor-space actions (N, 2)
END_NAMES = {1: "goal", 2: "collision", 3: "timeout"}
GENERALIZATION_SEED = 20221010  #: seed of the generalization pairs (env i seeded seed + i)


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


def _finite(obj: Any) -> Any:
    """``obj`` with every NaN / inf float (NumPy's too) replaced by None, as :func:`_f` does."""
    if isinstance(obj, Mapping):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return _f(obj)
    return obj


def _write_json(obj: Any, path: Path) -> Path:
    """Write ``obj`` atomically as strict JSON (non-finite floats become null; a bare NaN never
    reaches the file), with a new file's mode as ``write_text`` gives."""
    text = json.dumps(_finite(obj), indent=2, allow_nan=False) + "\n"
    return atomic_write(path, lambda f: f.write(text), mode=new_file_mode())


def as_policy(policy: Any) -> PolicyFn:
    """A callable obs (N, 24) -> actions (N, 2) (NumPy, float64). A ``torch.nn.Module`` (an
    :class:`~expertnav.core.agents.networks.Actor`) is wrapped to run without gradients on the CPU."""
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
    from expertnav.core.checkpoint import load_actor

    actor, meta = load_actor(run_dir)
    return as_policy(actor), meta


def _load_demos(demos) -> list:
    from expertnav.method.demos.io import load_demo_dir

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
        from expertnav.core.config import from_dict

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
    from expertnav.method.rewards import make_reward

    return make_reward("expert", dict(PAPER_COEFFICIENTS if coefficients is None else coefficients))


def resolve_coefficients(coefficients, source: Optional[str] = None) -> tuple[Optional[dict], str]:
    """The r_ep coefficients and where they come from: None -> (None, 'paper Table 3'); a path ->
    (:func:`expertnav.method.features.load_coefficients` of it, 'file PATH'); a mapping -> (it, ``source`` or
    'given')."""
    if coefficients is None:
        return None, "paper Table 3"
    if isinstance(coefficients, (str, os.PathLike)):
        from expertnav.method.features import load_coefficients

        return load_coefficients(coefficients), source or f"file {coefficients}"
    return dict(coefficients), source or "given"
