"""Export a trained actor to ONNX, with a JSON sidecar that says how to feed it.

``export_onnx(run_dir, onnx_path)`` reads ``RUN_DIR/checkpoints/latest.pt`` (the contract of
:mod:`expertnav.core.checkpoint`; a ``.pt`` path works too) and writes:

- ``onnx_path``: one graph, input ``obs`` float32 ``(N, 24)`` (dynamic N), the raw observation of
  eq 15 (the actor's own input scaling, lidar / 10, delta / 10, theta / pi, is inside the graph);
  outputs ``action`` float32 ``(N, 2)`` in actor space ``(-1, 1)^2`` and ``cmd`` float32 ``(N, 2)``
  = (v m/s, w rad/s) with ``v = (a0 + 1) / 2``, ``w = a1`` (docs/paper.md, "Robot, time and actions").
- ``onnx_path + ".json"``: the sidecar (:func:`expertnav.deploy.sidecar.sidecar`): observation
  layout, action mapping, lidar binning and bagging, thresholds, coefficients, expertnav version and
  the source run.

:class:`expertnav.deploy.runtime.Policy` (numpy and onnxruntime, no torch) loads the ONNX file and
builds the observation from a raw scan, pose and goal the way the simulator does;
:class:`expertnav.deploy.torch_policy.TorchPolicy` does the same with the checkpoint itself.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import torch
from torch import nn

from expertnav.core import constants as C
from expertnav.core.checkpoint import load_actor, resolve_checkpoint
from expertnav.core.fileio import atomic_write, new_file_mode
from expertnav.deploy.sidecar import (  # noqa: F401  (the sidecar helpers, re-exported)
    INPUT_NAME, OPSET, OUTPUT_NAMES, SIDECAR_SCHEMA, file_sha256, jsonable, sidecar, sidecar_path)


class ExportedPolicy(nn.Module):
    """The graph that is exported: ``obs (N, 24) -> (action (N, 2), cmd (N, 2))``."""

    def __init__(self, actor: nn.Module) -> None:
        super().__init__()
        self.actor = actor

    def forward(self, obs: torch.Tensor):
        a = self.actor(obs)
        cmd = C.action_to_command(a)  # v = (a0 + 1) / 2, w = a1
        return a, cmd


def export_onnx(run_dir: str | os.PathLike, onnx_path: str | os.PathLike) -> Path:
    """Export the actor of ``run_dir`` (or of a ``.pt`` checkpoint) to ``onnx_path``; returns it.

    Also writes the sidecar ``onnx_path + ".json"``. Both files are written atomically, with the
    mode a newly created file gets (0o666 less the umask), so other users (a ROS node) can read them.
    """
    ckpt = resolve_checkpoint(run_dir)
    actor, meta = load_actor(ckpt)
    onnx_path = Path(onnx_path)
    model = ExportedPolicy(actor).eval()
    example = torch.zeros(2, C.OBS_DIM, dtype=torch.float32)

    def write_onnx(f) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation notice
            kw = dict(input_names=[INPUT_NAME], output_names=list(OUTPUT_NAMES), opset_version=OPSET,
                      dynamic_axes={INPUT_NAME: {0: "N"}, "action": {0: "N"}, "cmd": {0: "N"}})
            try:
                torch.onnx.export(model, (example,), f, dynamo=False, **kw)
            except TypeError:  # a torch without the dynamo switch
                torch.onnx.export(model, (example,), f, **kw)

    # a new file's mode (0o666 less the umask) even over an older export, so that a ROS node
    # running as another user can read them
    atomic_write(onnx_path, write_onnx, binary=True, mode=new_file_mode())
    side = sidecar(meta, ckpt, onnx_path)
    side["onnx_sha256"] = file_sha256(onnx_path)

    text = json.dumps(jsonable(side), indent=2, allow_nan=False) + "\n"
    atomic_write(sidecar_path(onnx_path), lambda f: f.write(text), mode=new_file_mode())
    return onnx_path
