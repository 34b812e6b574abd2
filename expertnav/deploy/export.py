"""Export a trained actor to ONNX, with a JSON sidecar that says how to feed it.

``export_onnx(run_dir, onnx_path)`` reads ``RUN_DIR/checkpoints/latest.pt`` (the contract of
:mod:`expertnav.core.checkpoint`; a ``.pt`` path works too) and writes:

- ``onnx_path``: one graph, input ``obs`` float32 ``(N, 24)`` (dynamic N), the raw observation of
  eq 15 (the actor's own input scaling, lidar / 10, delta / 10, theta / pi, is inside the graph);
  outputs ``action`` float32 ``(N, 2)`` in actor space ``(-1, 1)^2`` and ``cmd`` float32 ``(N, 2)``
  = (v m/s, w rad/s) with ``v = (a0 + 1) / 2``, ``w = a1`` (docs/paper.md, "Robot, time and actions").
- ``onnx_path + ".json"``: the sidecar (:func:`sidecar`): observation layout, action mapping,
  lidar binning and bagging, thresholds, coefficients, expertnav version and the source run.

:class:`expertnav.deploy.runtime.Policy` loads either file kind and builds the observation from a raw
scan, pose and goal the way the simulator does.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import os
import warnings
from pathlib import Path
from typing import Any, Optional

import torch
from torch import nn

from expertnav.core import constants as C
from expertnav.core.checkpoint import load_actor, resolve_checkpoint
from expertnav.core.fileio import atomic_write, new_file_mode

OPSET = 17
INPUT_NAME = "obs"
OUTPUT_NAMES = ("action", "cmd")
SIDECAR_SCHEMA = "expertnav-onnx-sidecar/1"


class ExportedPolicy(nn.Module):
    """The graph that is exported: ``obs (N, 24) -> (action (N, 2), cmd (N, 2))``."""

    def __init__(self, actor: nn.Module) -> None:
        super().__init__()
        self.actor = actor

    def forward(self, obs: torch.Tensor):
        a = self.actor(obs)
        cmd = C.action_to_command(a)  # v = (a0 + 1) / 2, w = a1
        return a, cmd


def sidecar_path(onnx_path: str | os.PathLike) -> Path:
    """``policy.onnx`` -> ``policy.onnx.json``."""
    p = Path(onnx_path)
    return p.with_name(p.name + ".json")


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of the file at ``path`` (the sidecar's ``onnx_sha256``, ``checkpoint_sha256``)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def sidecar(meta: dict, ckpt_path: Optional[Path] = None, onnx_path: Optional[Path] = None) -> dict[str, Any]:
    """The sidecar dict for a policy with checkpoint ``meta`` (from :func:`load_actor`)."""
    from expertnav import __version__

    cfg = meta.get("config") or {}
    sim = (cfg.get("env") or {}).get("sim") or {}
    reward = cfg.get("reward") or {}
    source: dict[str, Any] = {"checkpoint": None, "run_dir": None}
    if ckpt_path is not None:
        ckpt_path = Path(ckpt_path).resolve()
        run_dir = ckpt_path.parent.parent if ckpt_path.parent.name == "checkpoints" else None
        source = {"checkpoint": str(ckpt_path), "checkpoint_sha256": file_sha256(ckpt_path),
                  "run_dir": None if run_dir is None else str(run_dir)}
    for key in ("step", "env_steps", "updates", "episodes"):
        if key in meta and isinstance(meta[key], (int, float)):
            source[key] = meta[key]
    return {
        "schema": SIDECAR_SCHEMA,
        "expertnav_version": __version__,
        "checkpoint_expertnav_version": meta.get("expertnav_version"),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "onnx": None if onnx_path is None else Path(onnx_path).name,
        "opset": OPSET,
        "source": source,
        "inputs": {INPUT_NAME: {"dtype": "float32", "shape": ["N", C.OBS_DIM]}},
        "outputs": {"action": {"dtype": "float32", "shape": ["N", C.ACT_DIM]},
                    "cmd": {"dtype": "float32", "shape": ["N", C.ACT_DIM]}},
        "observation": {
            "dim": C.OBS_DIM,
            "dtype": "float32",
            "layout": [
                {"slice": [0, C.N_BAGS], "name": "lidar_bags", "unit": "m",
                 "range": [0.0, C.MAX_RANGE], "doc": "min of each bag of 9 consecutive 1-deg beams"},
                {"index": C.N_BAGS, "name": "delta", "unit": "m", "doc": "distance from robot to goal"},
                {"index": C.N_BAGS + 1, "name": "theta", "unit": "rad",
                 "doc": "atan2(goal - position) minus heading, wrapped to (-pi, pi]"},
                {"index": C.N_BAGS + 2, "name": "v_prev", "unit": "m/s",
                 "doc": "previous executed linear velocity, clipped to [0, 1]"},
                {"index": C.N_BAGS + 3, "name": "w_prev", "unit": "rad/s",
                 "doc": "previous executed angular velocity, clipped to [-1, 1]"},
            ],
            "scaling": {
                "inside_graph": bool(meta.get("scale_inputs", True)),
                "doc": "feed raw values; the graph multiplies lidar and delta by 1/10 and theta by 1/pi"
                       if meta.get("scale_inputs", True) else "no input scaling: the actor sees raw values",
            },
        },
        "action": {
            "space": "actor space, tanh output in (-1, 1)^2",
            "mapping": "v = (a0 + 1) / 2 [m/s], w = a1 [rad/s]",
            "v_range": [C.V_MIN, C.V_MAX],
            "w_range": [C.W_MIN, C.W_MAX],
            "cmd_output": "the graph's 'cmd' output is (v, w) already mapped",
        },
        "lidar": {
            "beams": C.N_BEAMS,
            "beam_width_deg": 1.0,
            "fov_deg": [-90.0, 90.0],
            "beam_centres_deg": [C.BEAM_ANGLES_DEG[0], C.BEAM_ANGLES_DEG[-1]],
            "binning": "beam k is the min of the raw readings at angles in [-90 + k, -89 + k) deg, "
                       "angles relative to the robot's heading, counter-clockwise (expertnav.deploy.scan.bin_scan)",
            "max_range": C.MAX_RANGE,
            "rep117": {"+inf": "no return -> max_range", "-inf": "too close -> 0", "nan": "invalid, skipped"},
            "bags": C.N_BAGS,
            "beams_per_bag": C.N_BEAMS // C.N_BAGS,
            "bag_reduce": "min (NaN skipped)",
            "mode": sim.get("lidar_mode", "2d"),
            "mount_height": sim.get("mount_height"),
            "noise_std_in_training": sim.get("lidar_noise"),
        },
        "control": {"dt": C.DT, "rate_hz": 1.0 / C.DT},
        "thresholds": {"goal_delta": C.ETA_DELTA, "collision_l_min": C.ETA_L,
                       "robot_radius": C.ROBOT_RADIUS, "max_episode_steps": C.MAX_EPISODE_STEPS},
        "reward": {"name": reward.get("name"), "fit": reward.get("fit"),
                   "coefficients_file": reward.get("coefficients")},
        "coefficients": (meta.get("method") or {}).get("coefficients"),
        "paper_coefficients": dict(C.PAPER_COEFFICIENTS),
        "config": cfg or None,
    }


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

    text = json.dumps(_jsonable(side), indent=2, allow_nan=False) + "\n"
    atomic_write(sidecar_path(onnx_path), lambda f: f.write(text), mode=new_file_mode())
    return onnx_path


def _jsonable(o: Any) -> Any:
    """Plain JSON: tuples -> lists, non-finite floats -> strings ("inf", "nan")."""
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple, set)):
        return [_jsonable(v) for v in o]
    if isinstance(o, float) and not math.isfinite(o):
        return str(o)
    if o is None or isinstance(o, (bool, int, float, str)):
        return o
    return str(o)
