"""Open a policy file of either kind: an ONNX export or a PyTorch checkpoint / run folder, or
the pretrained policy shipped with the package.

:func:`load_policy` is what the ROS nodes and ``expertnav route`` / ``clean`` use for
``--policy``: an ``.onnx`` file runs with :class:`expertnav.deploy.runtime.Policy` (numpy and
onnxruntime), anything else with :class:`expertnav.deploy.torch_policy.TorchPolicy`, imported
only then (torch). The name ``pretrained`` (:data:`PRETRAINED`) is the package's own policy,
``expertnav/deploy/pretrained/policy.onnx`` and its sidecar (:func:`pretrained_path`), which must
say where it came from: its training ``config`` and a ``provenance`` with the ``commit`` and the
measured ``success`` (:func:`expertnav.deploy.sidecar.add_provenance`).
"""

from __future__ import annotations

import os
from pathlib import Path

from expertnav.deploy.runtime import Policy
from expertnav.deploy.sidecar import PROVENANCE_KEYS, read_sidecar, sidecar_path

PRETRAINED = "pretrained"  #: the ``--policy`` name of the shipped policy
PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"  #: where the package keeps it (package data)
PRETRAINED_FILE = "policy.onnx"


def pretrained_path() -> Path:
    """The shipped policy's ONNX file, checked: FileNotFoundError when it or its sidecar is not in
    this install, ValueError when the sidecar does not say where it came from."""
    onnx = PRETRAINED_DIR / PRETRAINED_FILE
    sp = sidecar_path(onnx)
    for f in (onnx, sp):
        if not f.is_file():
            raise FileNotFoundError(f"--policy {PRETRAINED}: this expertnav install ships no pretrained policy ({f} "
                                    "is absent); pass an .onnx file from `expertnav export` instead")
    meta = read_sidecar(sp, onnx)
    prov = meta.get("provenance") if isinstance(meta.get("provenance"), dict) else {}
    missing = ([] if meta.get("config") else ["config"]) + [f"provenance.{k}" for k in PROVENANCE_KEYS
                                                            if not prov.get(k)]
    if missing:
        raise ValueError(f"{sp}: the pretrained policy's sidecar does not say where it came from (no "
                         f"{', '.join(missing)}; see expertnav.deploy.sidecar.add_provenance)")
    return onnx


def resolve_policy(spec: str | os.PathLike) -> Path:
    """``spec`` as a path: :func:`pretrained_path` for ``pretrained``, else the path itself."""
    return pretrained_path() if str(spec) == PRETRAINED else Path(spec)


def provenance_line(policy: Policy) -> str:
    """One line on where ``policy`` came from, from its sidecar ('' when it says nothing)."""
    prov = (getattr(policy, "meta", None) or {}).get("provenance")
    if not isinstance(prov, dict):
        return ""
    success = prov.get("success")
    rates = ", ".join(f"{k} {v}" for k, v in success.items()) if isinstance(success, dict) else str(success)
    return f"trained at commit {prov.get('commit')}; measured: {rates}"


def load_policy(path: str | os.PathLike, threads: int = 1) -> Policy:
    """A :class:`~expertnav.deploy.runtime.Policy` for an ``.onnx`` file or ``pretrained``
    (``threads``: onnxruntime's intra-op threads), else a
    :class:`~expertnav.deploy.torch_policy.TorchPolicy` for a checkpoint or run folder; ImportError
    naming the extra when torch is missing."""
    p = resolve_policy(path)
    if p.suffix.lower() == ".onnx":
        return Policy(p, threads=threads)
    try:
        from expertnav.deploy.torch_policy import TorchPolicy
    except ImportError as e:
        raise ImportError(f"{p}: running a PyTorch checkpoint needs torch ({e}): install "
                          f"'expertnav[train]', or export it to ONNX where it was trained (`expertnav export "
                          f"{p} --onnx policy.onnx`) and pass policy.onnx") from None
    return TorchPolicy(p)
