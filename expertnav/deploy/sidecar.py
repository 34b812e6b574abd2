"""The ONNX export's file names and JSON sidecar: what the robot runtime reads (no torch).

:mod:`expertnav.deploy.export` (torch) writes ``policy.onnx`` and its sidecar ``policy.onnx.json``
with these helpers; :mod:`expertnav.deploy.runtime` (numpy and onnxruntime only) reads them back.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any, Optional

from expertnav.core import constants as C

OPSET = 17
INPUT_NAME = "obs"
OUTPUT_NAMES = ("action", "cmd")
SIDECAR_SCHEMA = "expertnav-onnx-sidecar/1"
#: what a shipped policy's sidecar says of where it came from, besides its ``config``
#: (:func:`add_provenance`): the commit it was trained at and its measured success
PROVENANCE_KEYS = ("commit", "success")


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
    """The sidecar dict for a policy with checkpoint ``meta`` (from :func:`expertnav.core.checkpoint.load_actor`)."""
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
                       "angles relative to the robot's heading, counter-clockwise (expertnav.core.scan.bin_scan)",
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


def read_sidecar(sp: Path, onnx_path: Path) -> dict:
    """The sidecar ``sp`` of ``onnx_path``; ValueError if it is not JSON or describes another export
    (its ``onnx_sha256`` is not the file's: a later export whose sidecar write failed, a copied file)."""
    try:
        meta = json.loads(sp.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{sp}: not a JSON sidecar ({e})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{sp}: not a JSON sidecar (a {type(meta).__name__}, not an object)")
    want = meta.get("onnx_sha256")
    if want is not None and want != file_sha256(onnx_path):
        raise ValueError(f"{sp} describes another export than {onnx_path} (its onnx_sha256 differs): "
                         "export again with `expertnav export`, or remove the stale sidecar")
    return meta


def jsonable(o: Any) -> Any:
    """Plain JSON: tuples -> lists, non-finite floats -> strings ("inf", "nan")."""
    if isinstance(o, dict):
        return {str(k): jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple, set)):
        return [jsonable(v) for v in o]
    if isinstance(o, float) and not math.isfinite(o):
        return str(o)
    if o is None or isinstance(o, (bool, int, float, str)):
        return o
    return str(o)


def add_provenance(onnx_path: str | os.PathLike, commit: str, success: dict, note: str = "") -> Path:
    """Record where an exported policy came from in its sidecar, as a policy shipped with the
    package needs (``expertnav/deploy/pretrained/``): ``provenance = {commit, success, note}``,
    ``commit`` the git commit it was trained at, ``success`` its measured rates (e.g.
    ``{"success": 0.97, "episodes": 100, "world": "expert_hall", "date": "..."}``). The sidecar's
    ``config`` is the training config already. Rewrites the sidecar atomically; returns its path.
    ValueError if the sidecar is missing, describes another export, or ``commit`` is empty."""
    from expertnav.core.fileio import atomic_write

    onnx_path = Path(onnx_path)
    sp = sidecar_path(onnx_path)
    if not sp.is_file():
        raise ValueError(f"{sp}: no sidecar beside {onnx_path} (export it with `expertnav export`)")
    if not (isinstance(commit, str) and commit.strip()):
        raise ValueError(f"{sp}: provenance needs the commit the policy was trained at, got {commit!r}")
    if not isinstance(success, dict) or not success:
        raise ValueError(f"{sp}: provenance needs the measured success as a mapping, got {success!r}")
    meta = read_sidecar(sp, onnx_path)
    meta["provenance"] = jsonable({"commit": commit.strip(), "success": success, "note": note})
    return atomic_write(sp, lambda f: json.dump(meta, f, indent=2))
