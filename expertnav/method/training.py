"""The paper's method plugged into the core training loop: its reward (eqs 10-14, 18 or a baseline of
section 6), its expert buffer E mixed into every batch (section 4.2) and the coefficients stored with
every policy checkpoint. `expertnav train` runs :func:`train_command`."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

from expertnav.core import train as core_train
from expertnav.core.config import ConfigError
from expertnav.core.constants import PAPER_COEFFICIENTS
from expertnav.method.config import Config, load_config
from expertnav.method.expert_buffer import build_expert_buffer
from expertnav.method.rewards import reward_from_config

DEFAULT_CONFIG = Path(__file__).parents[1] / "configs" / "ours_w_buffer.yaml"


def coefficients(cfg: Config) -> Optional[dict]:
    """The expert-feature coefficients the run's reward uses (None for a baseline reward)."""
    if cfg.reward.name != "expert":
        return None
    if cfg.reward.coefficients:
        from expertnav.method.features import load_coefficients

        return load_coefficients(cfg.reward.coefficients, fit=cfg.reward.fit)
    return dict(PAPER_COEFFICIENTS)


def method_plugins(cfg: Config) -> core_train.Plugins:
    """The reward, E (when ``buffer.e_batch > 0``) and the checkpoint metadata of ``cfg``."""
    reward_fn = reward_from_config(cfg.reward)
    E = None
    if cfg.buffer.e_batch > 0 or cfg.buffer.e_batch_start:
        if not cfg.buffer.demos:
            raise ConfigError(f"buffer.e_batch is {cfg.buffer.e_batch} but buffer.demos is not set: give the "
                              "folder of demonstrations that fills E, or set buffer.e_batch: 0 ('w/o buffer'); "
                              "recipe.yaml is the base of the method configs, not a method")
        E = build_expert_buffer(cfg.buffer.demos, reward_fn, cfg.buffer.n_step, cfg.agent.discount)
    metadata = {"coefficients": coefficients(cfg)}
    if cfg.reward.name == "expert_nonlinear":
        metadata["nonlinear_model"] = str(cfg.reward.model)
    return core_train.Plugins(reward_fn=reward_fn, extra=E, extra_batch=cfg.buffer.e_batch,
                              extra_batch_start=cfg.buffer.e_batch_start, extra_anneal=cfg.buffer.e_anneal_steps,
                              metadata=metadata)


def train(cfg: Config, out: str | Path, resume: bool = False, progress: bool = True,
          total_steps: Optional[int] = None, max_threads: Optional[int] = None,
          max_train_s: Optional[float] = None, on_eval=None) -> dict:
    """:func:`expertnav.core.train.train` of a method config with :func:`method_plugins`."""
    return core_train.train(cfg, out, method_plugins, resume=resume, progress=progress, total_steps=total_steps,
                            max_threads=max_threads, max_train_s=max_train_s, on_eval=on_eval)


def train_command(config=None, out=None, steps=None, seed=None, resume=False, device=None) -> dict:
    """`expertnav train`: load the config (with ``resume`` and no ``config``: the run's own
    ``config.yaml``), apply command-line overrides, train, print a summary."""
    overrides: dict = {"train": {}, "agent": {}}
    if steps is not None:
        overrides["train"]["steps"] = steps
    if seed is not None:
        overrides["train"]["seed"] = seed
    if device is not None:
        overrides["agent"]["device"] = device
    if config is None and resume and out is not None and (Path(out) / "config.yaml").is_file():
        config = Path(out) / "config.yaml"  # the run's own resolved config
    cfg = load_config(config or DEFAULT_CONFIG, overrides)
    summary = train(cfg, out, resume=resume)
    print(core_train.format_summary(summary, cfg.train.eval_episodes))
    return summary
