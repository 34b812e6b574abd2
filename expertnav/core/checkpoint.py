"""Policy checkpoints: the contract between the trainer and everything that deploys an actor.

The trainer (``expertnav.core.train``) writes ``RUN_DIR/checkpoints/latest.pt`` (and any other ``*.pt``)
with :func:`save_policy_checkpoint`; ``expertnav export``, :class:`expertnav.deploy.runtime.Policy`,
``expertnav evaluate`` and the ROS node read it with :func:`load_actor`.

A policy checkpoint is a ``torch.save`` file holding a dict with at least:

``"format"``       ``"expertnav-policy/1"`` (this contract; absent in files from other writers)
``"actor"``        the actor's ``state_dict()``: of :func:`expertnav.core.agents.make_actor` of the
                   config's ``agent`` (the paper's :class:`~expertnav.core.agents.networks.Actor`, or
                   the :class:`~expertnav.core.agents.mlp.MLPActor` of ``config["agent"]["network"]``)
``"config"``       the resolved run config as a plain dict, ``expertnav.core.config.to_dict(Config)``
                   (``config["agent"]["scale_inputs"]`` says how the actor scales its inputs,
                   ``config["agent"]["network"]`` which actor it is: 'paper' where it is missing)
``"method"``       what the method that trained it stores (:class:`expertnav.core.train.Plugins`
                   ``metadata``: the paper's method stores ``{"coefficients": {"o_v", "o_w",
                   "phi_v", "phi_w"} or None}``), or None; files of the first format kept
                   the coefficients as a top-level ``"coefficients"``, read as
                   ``{"coefficients": ...}``
``"scale_inputs"`` bool, a copy of ``config["agent"]["scale_inputs"]`` (readable without a config)
``"expertnav_version"``

plus any extra keys the trainer passes (``step``, ``agent`` = ``agent.state_dict()`` for resuming,
``metrics``...): they are kept and returned in ``meta`` by :func:`load_actor`. For files that
were not written by :func:`save_policy_checkpoint`, :func:`load_actor` also accepts the actor
weights under ``ckpt["agent"]["actor"]`` (a bare ``OffPolicyAgent.state_dict()`` nested under
``"agent"``).

Files are written atomically (a temporary file in the same folder, then ``os.replace``; mode 0644,
or the mode of the file replaced), so a reader never sees half a checkpoint while training runs.
Loading (:func:`torch_load`) first tries ``torch.load(weights_only=True)`` and falls back to a full
unpickle only for ``torch.save`` archives that hold other Python objects (such as NumPy RNG
states): only load checkpoints you trust. Any other file gives a ValueError naming it.
"""

from __future__ import annotations

import dataclasses
import os
import pickle
import zipfile
from pathlib import Path
from typing import Any, Mapping, Optional

import torch

from expertnav.core.fileio import atomic_write

FORMAT = "expertnav-policy/1"
LATEST = Path("checkpoints") / "latest.pt"  #: relative to a run folder


def resolve_checkpoint(path: str | os.PathLike) -> Path:
    """A ``.pt`` file as is; a run folder -> ``RUN_DIR/checkpoints/latest.pt``."""
    p = Path(path)
    if p.is_dir():
        cand = p / LATEST
        if not cand.is_file():
            raise FileNotFoundError(f"{p}: a run folder without {LATEST} (has training written a checkpoint?)")
        return cand
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such checkpoint file or run folder")
    return p


def _plain(obj: Any) -> Any:
    """Config dataclass -> plain dict; a dict stays as is."""
    if obj is None:
        return None
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        from expertnav.core.config import to_dict

        return to_dict(obj)
    if isinstance(obj, Mapping):
        return dict(obj)
    raise TypeError(f"config must be a Config dataclass or a dict, got {type(obj).__name__}")


def _plain_data(x: Any) -> Any:
    """Mappings, sequences and numbers as plain dicts, lists and floats (a safe weights-only load
    reads them back)."""
    if isinstance(x, Mapping):
        return {str(k): _plain_data(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain_data(v) for v in x]
    if isinstance(x, (bool, str)) or x is None:
        return x
    return float(x)


def _scale_inputs(config: Optional[Mapping]) -> Optional[bool]:
    try:
        return bool(config["agent"]["scale_inputs"])  # type: ignore[index]
    except (KeyError, TypeError):
        return None


def save_policy_checkpoint(path: str | os.PathLike, actor: torch.nn.Module, config: Any,
                           method: Optional[Mapping[str, Any]] = None, **extra: Any) -> Path:
    """Write a policy checkpoint (see the module docstring) atomically; returns its path.

    ``actor``: the actor of ``config``'s ``agent.network`` (its weights are copied to the CPU).
    ``config``: a :class:`expertnav.core.config.Config` or its ``to_dict`` form. ``method``: the
    method's metadata (plain data), or None. ``extra``: more keys to store (``step``,
    ``agent``...); they must not shadow the contract's keys.
    """
    from expertnav import __version__

    path = Path(path)
    cfg = _plain(config)
    clash = set(extra) & {"format", "actor", "config", "method", "coefficients", "scale_inputs",
                         "expertnav_version"}
    if clash:
        raise ValueError(f"save_policy_checkpoint: extra keys {sorted(clash)} are reserved")
    scale = _scale_inputs(cfg)
    if scale is None:
        scale = bool(getattr(getattr(actor, "scale", None), "enabled", True))
    payload = {
        "format": FORMAT,
        "actor": {k: v.detach().cpu().clone() for k, v in actor.state_dict().items()},
        "config": cfg,
        "method": None if method is None else _plain_data(method),
        "scale_inputs": scale,
        "expertnav_version": __version__,
        **extra,
    }
    return atomic_torch_save(payload, path)


def atomic_torch_save(obj, path: str | os.PathLike) -> Path:
    """torch.save to ``path`` atomically (:func:`expertnav.core.fileio.atomic_write`): a crash at any
    moment leaves either the old file or the new one, never half a file; mode 0644, or the mode of
    the file replaced (a ROS node running as another user must read the policy)."""
    return atomic_write(path, lambda f: torch.save(obj, f), binary=True)


def torch_load(path: str | os.PathLike, weights_only: bool = True) -> Any:
    """``torch.load`` of a ``torch.save`` file onto the CPU, or a ValueError naming the file.

    ``weights_only``: try the safe loader first and fall back to a full unpickle only for files
    that hold other Python objects (trusted files only); ``False``: the full unpickle at once.
    Anything that is not a readable ``torch.save`` archive (empty, truncated, another format) is
    never unpickled."""
    p = Path(path)
    if not zipfile.is_zipfile(p):
        raise ValueError(f"{p}: not a checkpoint (expected a file written by torch.save: an empty, truncated "
                         f"or foreign file)")
    try:
        if weights_only:
            try:
                return torch.load(p, map_location="cpu", weights_only=True)
            except pickle.UnpicklingError:  # other Python objects inside (trusted files only)
                pass
        return torch.load(p, map_location="cpu", weights_only=False)
    except Exception as e:  # a damaged archive: one clear message instead of the unpickler's
        first = str(e).strip().splitlines()[0] if str(e).strip() else ""
        raise ValueError(f"{p}: not a readable checkpoint ({type(e).__name__}{': ' + first if first else ''})") \
            from None


def load_checkpoint(path: str | os.PathLike) -> dict:
    """The raw checkpoint dict of a ``.pt`` file or run folder (CPU tensors)."""
    p = resolve_checkpoint(path)
    ckpt = torch_load(p)
    if not isinstance(ckpt, dict):
        raise ValueError(f"{p}: not a policy checkpoint (a {type(ckpt).__name__}, expected a dict)")
    return ckpt


def load_actor(path: str | os.PathLike):
    """Load the actor of a checkpoint (``.pt`` file or run folder) -> ``(actor, meta)``.

    The actor is the network the checkpoint's config names (``agent.network``; the paper's
    :class:`~expertnav.core.agents.networks.Actor` without one), on the CPU in eval mode with
    gradients off. ``meta`` is the checkpoint dict
    without the weights (``config``, ``method``, ``scale_inputs``, ``expertnav_version``,
    the trainer's extra keys except ``agent``) plus ``path`` (str, the file read).
    """
    from expertnav.core.agents import make_actor

    p = resolve_checkpoint(path)
    ckpt = load_checkpoint(p)
    state = ckpt.get("actor")
    if state is None and isinstance(ckpt.get("agent"), Mapping):
        state = ckpt["agent"].get("actor")
    if state is None:
        raise ValueError(f"{p}: no actor weights (expected the key 'actor'; see expertnav.core.checkpoint)")
    config = ckpt.get("config")
    scale = ckpt.get("scale_inputs")
    if scale is None:
        scale = _scale_inputs(config)
    if scale is None:
        scale = True  # the AgentConfig default
    agent = _actor_config(config, bool(scale), p)
    actor = make_actor(agent)
    try:
        actor.load_state_dict(state)
    except RuntimeError as e:
        raise ValueError(f"{p}: actor weights do not fit expertnav's {type(actor).__name__} "
                         f"(agent.network {_network_name(agent.network)}): {e}") from None
    actor.eval().requires_grad_(False)
    meta = {k: v for k, v in ckpt.items() if k not in ("actor", "agent")}
    meta.setdefault("config", None)
    meta["method"] = method_metadata(meta)
    meta.pop("coefficients", None)
    meta["scale_inputs"] = bool(scale)
    meta["path"] = str(p)
    return actor, meta


def method_metadata(ckpt: Mapping[str, Any]) -> Optional[dict]:
    """The method's metadata of a raw checkpoint dict; the first format kept the coefficients at the top level."""
    if "method" in ckpt:
        return ckpt["method"]
    return {"coefficients": ckpt.get("coefficients")}


def _actor_config(config: Optional[Mapping], scale: bool, p: Path):
    """The :class:`~expertnav.core.config.AgentConfig` that builds a checkpoint's actor: its
    config's ``agent.network`` ('paper' where the config or the key is missing) and ``scale``."""
    from expertnav.core.config import AgentConfig, from_dict

    try:
        network = config["agent"].get("network", "paper")  # type: ignore[index, union-attr]
    except (KeyError, TypeError, AttributeError):
        network = "paper"
    return from_dict(AgentConfig, {"scale_inputs": scale, "network": network}, where=f"{p}: config.agent")


def _network_name(network: Any) -> str:
    """'paper', or the mapping of an MLP network as its config writes it."""
    from expertnav.core.config import to_dict

    return repr(to_dict(network))
