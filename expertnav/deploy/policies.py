"""Open a policy file of either kind: an ONNX export or a PyTorch checkpoint / run folder.

:func:`load_policy` is what the ROS node uses for ``--policy``: an ``.onnx`` file runs with
:class:`expertnav.deploy.runtime.Policy` (numpy and onnxruntime), anything else with
:class:`expertnav.deploy.torch_policy.TorchPolicy`, imported only then (torch).
"""

from __future__ import annotations

import os
from pathlib import Path

from expertnav.deploy.runtime import Policy


def load_policy(path: str | os.PathLike, threads: int = 1) -> Policy:
    """A :class:`~expertnav.deploy.runtime.Policy` for an ``.onnx`` file (``threads``: onnxruntime's
    intra-op threads), else a :class:`~expertnav.deploy.torch_policy.TorchPolicy` for a checkpoint or
    run folder; ImportError naming the extra when torch is missing."""
    p = Path(path)
    if p.suffix.lower() == ".onnx":
        return Policy(p, threads=threads)
    try:
        from expertnav.deploy.torch_policy import TorchPolicy
    except ImportError as e:
        raise ImportError(f"{p}: running a PyTorch checkpoint needs torch ({e}): install "
                          f"'expertnav[train]', or export it to ONNX where it was trained (`expertnav export "
                          f"{p} --onnx policy.onnx`) and pass policy.onnx") from None
    return TorchPolicy(p)
