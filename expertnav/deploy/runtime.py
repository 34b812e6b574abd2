"""Run a trained policy on a robot: raw scan, pose, goal and last command -> (v, w).

``Policy(path)`` loads an ONNX file written by :func:`expertnav.deploy.export.export_onnx`
(``expertnav export RUN --onnx policy.onnx``) and runs it with onnxruntime. This module imports
numpy and onnxruntime only (``pip install 'expertnav[robot]'``): no torch, no simulator. A PyTorch
checkpoint (``.pt`` file or run folder) is refused with a ValueError saying how to export it;
:class:`expertnav.deploy.torch_policy.TorchPolicy` runs one directly, where torch is installed,
with the same interface (:func:`expertnav.deploy.policies.load_policy` picks the class by file kind).
Then::

    v, w = policy.act(ranges, angle_min, angle_increment, pose=(x, y, yaw), goal=(gx, gy),
                      last_cmd=(v_prev, w_prev))

builds the observation of eq 15 exactly as the simulator does (``BatchSim._sense``):

1. the scan, any resolution and field of view, is binned into the simulator's 180 beams of
   1 deg over [-90, +90] deg (:func:`expertnav.deploy.scan.bin_scan`: each beam is the min of the raw
   readings in its bin; ROS REP 117: +inf = no return -> 10 m, -inf = too close -> 0 m, NaN =
   invalid, skipped in its bin; finite readings above ``range_max`` are invalid too, as the
   LaserScan message says, unless ``over_range_free``; a bin with no valid reading takes its
   nearest neighbour's value, for gaps of at most ``MAX_GAP_DEG``). The scan frame is the robot frame
   (x forward, angles counter-clockwise, lidar at the body centre);
2. bagged into 20 bags of 9 beams, each the min (:func:`expertnav.core.obs.bag_scan`, as the simulator);
3. delta = |goal - (x, y)|, theta = atan2(goal - (x, y)) - yaw wrapped to (-pi, pi]
   (:func:`expertnav.core.obs.wrap_angle`); v_{t-1}, w_{t-1} = ``last_cmd`` clipped to
   [0, 1] x [-1, 1] (the simulator keeps the executed, clipped command).

Pose and goal must be in the same frame (e.g. both in ``odom``). To follow a path instead of
going straight to a goal, :class:`~expertnav.deploy.pathfollow.PathFollower` (numpy only, re-exported
here) turns the pose into the waypoint to pass as ``goal``: ``goal = follower.update(pose)``, done
when ``follower.done(pose)``.

Inputs that cannot give a trustworthy command raise :class:`UnusableInput` (a ``ValueError``),
never a command. The caller (the ROS node) then stops the robot. :meth:`Policy.act` also raises
:class:`ObstacleTooClose` (an UnusableInput) when the binned scan's minimum is below the collision
threshold 0.3 m, a state the policy never acted in. Refused:

- ranges that are not a 1-D array of numbers, or empty;
- a non-finite ``angle_min`` or ``angle_increment``, or ``angle_increment == 0``;
- a length that does not fit its angles: the readings span more than 360 deg
  (``(n - 1) * |angle_increment| > 360 deg + |angle_increment| / 2``), or, where ``angle_max`` is
  given, ``n`` differs by more than 1 from ``(angle_max - angle_min) / angle_increment + 1``;
- any negative finite range (-inf is REP 117's "too close" and is allowed);
- no reading inside the front 180 deg, valid readings that cover less than half of it
  (``MIN_FRONT_COVERAGE``, from the first to the last 1-deg bin with a valid reading), a run of
  more than 9 deg (``MAX_GAP_DEG``, one bag; or two angle increments for a sparser lidar) inside
  it without a valid reading (a masked sector, a blind spot straight ahead: filling it from the
  neighbours would show free space), or more than half of the front readings invalid: NaN,
  finite and below ``range_min``, or finite and above ``range_max`` (``MAX_NAN_FRACTION`` = 0.5,
  counted over the readings at angles in [-90, +90] deg). With ``over_range_free=True`` a finite
  reading above ``range_max`` is no return (10 m) instead;
- a pose (x, y, yaw), goal (x, y) or last command (v, w) with a wrong shape or a non-finite value.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np

from expertnav.core import constants as C
from expertnav.deploy.pathfollow import PathFollower  # noqa: F401  (re-exported: a path in place of a goal)
from expertnav.deploy.scan import bin_readings, fill_empty_bins, longest_gap, valid_readings
from expertnav.core.obs import bag_scan, wrap_angle
from expertnav.deploy.sidecar import INPUT_NAME, read_sidecar, sidecar_path

MAX_NAN_FRACTION = 0.5  #: refuse a scan with more than this fraction of invalid (NaN) readings in the front 180 deg
MIN_FRONT_COVERAGE = 0.5  #: refuse a scan whose valid readings span less than this fraction of the front 180 deg
MAX_GAP_DEG = 9  #: refuse a scan with a longer run of front bins without a valid reading (one bag; or 2 increments)
_TOL_DEG = 1e-6


class UnusableInput(ValueError):
    """Inputs from which no command may be computed (the robot should stop)."""


class ObstacleTooClose(UnusableInput):
    """The scan's l_min is below the collision threshold (eta_l = 0.3 m): in training such a state
    ended the episode as a collision, so the policy never learned to act in it (the robot should
    stop, and a person drive it clear)."""


# ----------------------------------------------------------------------------- validation
def _vector(x: Any, n: int, name: str) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise UnusableInput(f"{name}: expected {n} numbers, got {x!r}") from None
    if a.shape != (n,):
        raise UnusableInput(f"{name}: expected {n} numbers, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise UnusableInput(f"{name}: non-finite value in {a.tolist()}")
    return a


def _scalar(x: Any, name: str) -> float:
    try:
        f = float(x)
    except (TypeError, ValueError):
        raise UnusableInput(f"{name}: expected a number, got {x!r}") from None
    if not math.isfinite(f):
        raise UnusableInput(f"{name}: non-finite value {f!r}")
    return f


def binned_scan(ranges: Any, angle_min: float, angle_increment: float, *, angle_max: Optional[float] = None,
                range_min: Optional[float] = None, range_max: Optional[float] = None,
                max_nan_fraction: float = MAX_NAN_FRACTION,
                min_front_coverage: float = MIN_FRONT_COVERAGE,
                over_range_free: bool = False) -> np.ndarray:
    """Check a raw scan and bin it into the simulator's ``(180,)`` beams (m); see the module doc.

    ``over_range_free``: read finite ranges above ``range_max`` as no return (10 m) rather than as
    invalid (the LaserScan message says to discard them; some filters write range_max + 1 for a
    reading they removed, and some drivers for no return)."""
    try:
        r = np.asarray(ranges, dtype=np.float64)
    except (TypeError, ValueError):
        raise UnusableInput("scan: ranges are not an array of numbers") from None
    if r.ndim != 1 or r.size == 0:
        raise UnusableInput(f"scan: expected a non-empty 1-D array of ranges, got shape {r.shape}")
    a0 = _scalar(angle_min, "scan.angle_min")
    inc = _scalar(angle_increment, "scan.angle_increment")
    if inc == 0.0:
        raise UnusableInput("scan: angle_increment is 0")
    n = r.size
    span = (n - 1) * abs(inc)
    if span > 2.0 * math.pi + 0.5 * abs(inc) + 1e-9:
        raise UnusableInput(f"scan: {n} readings at {math.degrees(inc):.4g} deg span {math.degrees(span):.1f} deg, "
                            "more than 360 deg (the length does not fit the angles)")
    if angle_max is not None:
        a1 = _scalar(angle_max, "scan.angle_max")
        expected = (a1 - a0) / inc + 1.0
        if abs(n - expected) > 1.0 + 1e-6:
            raise UnusableInput(f"scan: {n} readings, but angle_min {a0:.6g}, angle_max {a1:.6g} and increment "
                                f"{inc:.6g} rad make {expected:.1f} (the length does not fit the angles)")
    finite = np.isfinite(r)
    if (finite & (r < 0.0)).any():
        k = int(np.flatnonzero(finite & (r < 0.0))[0])
        raise UnusableInput(f"scan: negative range {r[k]!r} at index {k}")
    ang = np.degrees(a0 + np.arange(n) * inc)
    ang = np.mod(ang + 180.0, 360.0) - 180.0
    front = np.abs(ang) <= 90.0 + _TOL_DEG
    n_front = int(front.sum())
    if n_front == 0:
        raise UnusableInput("scan: no reading in the front 180 deg ([-90, +90] deg)")
    rmax = None if range_max is None or not math.isfinite(float(range_max)) or float(range_max) <= 0 \
        else float(range_max)
    rmin = None if range_min is None or not math.isfinite(float(range_min)) else float(range_min)
    bad = float((~valid_readings(r, rmin, rmax, over_range_free))[front].mean())
    if bad > max_nan_fraction:
        raise UnusableInput(f"scan: {100 * bad:.0f}% of the {n_front} readings in the front 180 deg are invalid "
                            f"(NaN, below range_min{'' if over_range_free else ' or above range_max'}; "
                            f"more than {100 * max_nan_fraction:.0f}%)")
    bins = bin_readings(r, a0, inc, range_max=rmax, range_min=rmin, over_range_free=over_range_free)
    have = ~np.isnan(bins)
    if not have.any():
        raise UnusableInput("scan: no valid reading in the front 180 deg")
    filled = np.flatnonzero(have)
    coverage = (filled[-1] - filled[0] + 1) / C.N_BEAMS  # bins are 1 deg
    if coverage < min_front_coverage:
        raise UnusableInput(f"scan: valid readings cover {100 * coverage:.0f}% of the front 180 deg "
                            f"(at least {100 * min_front_coverage:.0f}% needed)")
    gap, allowed = longest_gap(have), max(MAX_GAP_DEG, int(math.ceil(2.0 * abs(math.degrees(inc)))))
    if gap > allowed:
        start = int(filled[np.argmax(np.diff(filled))]) + 1 - 90
        raise UnusableInput(f"scan: no valid reading over {gap} deg of the front ({start} to {start + gap} deg; "
                            f"at most {allowed} deg may be filled from the neighbours)")
    return fill_empty_bins(bins)


def goal_vector(pose: Any, goal: Any) -> tuple[float, float]:
    """(delta, theta) exactly as ``BatchSim._sense`` computes them (theta wrapped to (-pi, pi])."""
    p = _vector(pose, 3, "pose (x, y, yaw)")
    g = _vector(goal, 2, "goal (x, y)")
    d = (g - p[:2])[None, :]
    delta = np.hypot(d[:, 0], d[:, 1])
    theta = wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - p[None, 2])
    return float(delta[0]), float(theta[0])


def build_observation(ranges: Any, angle_min: float, angle_increment: float, pose: Any, goal: Any,
                      last_cmd: Any, **scan_kw: Any) -> np.ndarray:
    """The float32 ``(24,)`` observation of eq 15 from raw inputs (see the module doc)."""
    scan = binned_scan(ranges, angle_min, angle_increment, **scan_kw)
    delta, theta = goal_vector(pose, goal)
    vw = _vector(last_cmd, 2, "last_cmd (v, w)")
    obs = np.empty(C.OBS_DIM, dtype=np.float32)
    obs[:C.N_BAGS] = bag_scan(scan)
    obs[C.N_BAGS] = delta
    obs[C.N_BAGS + 1] = theta
    obs[C.N_BAGS + 2] = np.clip(vw[0], C.V_MIN, C.V_MAX)
    obs[C.N_BAGS + 3] = np.clip(vw[1], C.W_MIN, C.W_MAX)
    return obs


# ----------------------------------------------------------------------------- policy
def not_onnx_message(path: Path) -> str:
    """Why :class:`Policy` refuses ``path`` (not an ``.onnx`` file), and what to do instead."""
    what = "a run folder" if path.is_dir() else "not an .onnx file"
    return (f"{path}: {what}; the robot runtime runs ONNX policies only: export it with "
            f"`expertnav export {path} --onnx policy.onnx` and pass policy.onnx (a PyTorch checkpoint runs "
            "with expertnav.deploy.torch_policy.TorchPolicy, where the train extra is installed)")


class Policy:
    """A deterministic policy loaded from an ONNX file (onnxruntime).

    ``backend`` is ``"onnx"``; ``meta`` is the ONNX sidecar (``{}`` when the sidecar is missing).
    ``path`` must end in ``.onnx``: a PyTorch checkpoint or run folder raises ValueError (export it
    with ``expertnav export RUN --onnx policy.onnx``, or run it with
    :class:`expertnav.deploy.torch_policy.TorchPolicy`).
    """

    backend = "onnx"

    def __init__(self, path: str | os.PathLike, threads: int = 1) -> None:
        self.path = Path(path)
        if self.path.suffix.lower() != ".onnx":
            raise ValueError(not_onnx_message(self.path))
        self._init_onnx(threads)

    def _init_onnx(self, threads: int) -> None:
        if not self.path.is_file():
            raise FileNotFoundError(f"{self.path}: no such ONNX file")
        try:
            import onnxruntime as ort
        except ImportError as e:
            raise ImportError(f"{self.path}: running an ONNX policy needs onnxruntime ({e}); "
                              "install it with `pip install 'expertnav[robot]'`") from None

        so = ort.SessionOptions()
        so.intra_op_num_threads = max(1, int(threads))
        so.inter_op_num_threads = 1
        self.session = ort.InferenceSession(str(self.path), sess_options=so, providers=["CPUExecutionProvider"])
        inputs = self.session.get_inputs()
        if len(inputs) != 1 or inputs[0].shape[-1] != C.OBS_DIM:
            raise ValueError(f"{self.path}: expected one input (N, {C.OBS_DIM}), got "
                             f"{[(i.name, i.shape) for i in inputs]}")
        self._input = inputs[0].name
        if self._input != INPUT_NAME:
            raise ValueError(f"{self.path}: input is named {self._input!r}, expected {INPUT_NAME!r}")
        self._outputs = [o.name for o in self.session.get_outputs()]
        if "action" not in self._outputs:
            raise ValueError(f"{self.path}: no 'action' output (outputs: {self._outputs})")
        sp = sidecar_path(self.path)
        self.meta = read_sidecar(sp, self.path) if sp.is_file() else {}
        dim = (self.meta.get("observation") or {}).get("dim", C.OBS_DIM)
        if dim != C.OBS_DIM:
            raise ValueError(f"{sp}: observation dim {dim}, this expertnav uses {C.OBS_DIM}")

    # -- batched network calls
    def action(self, obs: np.ndarray) -> np.ndarray:
        """Actor output ``(N, 2)`` in actor space for observations ``(N, 24)`` (or ``(24,)`` -> ``(2,)``)."""
        return self._run(obs)[0]

    def command(self, obs: np.ndarray) -> np.ndarray:
        """(v, w) ``(N, 2)`` in m/s, rad/s for observations ``(N, 24)`` (or ``(24,)`` -> ``(2,)``)."""
        return self._run(obs)[1]

    def _run(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.ascontiguousarray(obs, dtype=np.float32)
        single = x.ndim == 1
        a, cmd = self._forward(x.reshape(-1, C.OBS_DIM))
        return (a[0], cmd[0]) if single else (a, cmd)

    def _forward(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """float32 ``(N, 24)`` -> (action, cmd), float32 ``(N, 2)`` each."""
        out = dict(zip(self._outputs, self.session.run(None, {self._input: x})))
        a = np.asarray(out["action"], dtype=np.float32)
        cmd = np.asarray(out["cmd"], dtype=np.float32) if "cmd" in out else C.action_to_command(a)
        return a, cmd

    # -- raw inputs
    def observation(self, ranges: Any, angle_min: float, angle_increment: float, pose: Any, goal: Any,
                    last_cmd: Any, **scan_kw: Any) -> np.ndarray:
        """:func:`build_observation` (raises :class:`UnusableInput`)."""
        return build_observation(ranges, angle_min, angle_increment, pose, goal, last_cmd, **scan_kw)

    def act(self, ranges: Any, angle_min: float, angle_increment: float, pose: Sequence[float],
            goal: Sequence[float], last_cmd: Sequence[float], *, min_clearance: Optional[float] = C.ETA_L,
            **scan_kw: Any) -> tuple[float, float]:
        """Raw inputs -> (v m/s, w rad/s), clipped to [0, 1] x [-1, 1]. ``scan_kw``: ``angle_max``,
        ``range_min``, ``range_max`` of the LaserScan (optional) and ``over_range_free`` (see
        :func:`binned_scan`). Raises :class:`UnusableInput`; :class:`ObstacleTooClose` when the
        binned scan's minimum is below ``min_clearance`` (m; None: no check)."""
        obs = self.observation(ranges, angle_min, angle_increment, pose, goal, last_cmd, **scan_kw)
        l_min = float(obs[:C.N_BAGS].min())
        if min_clearance is not None and l_min < min_clearance:
            raise ObstacleTooClose(f"an obstacle is {l_min:.2f} m away (l_min < {min_clearance} m, "
                                   "a collision in training)")
        cmd = self.command(obs)
        v, w = float(cmd[0]), float(cmd[1])
        if not (math.isfinite(v) and math.isfinite(w)):  # a broken network; never command it
            raise UnusableInput(f"policy output is not finite: ({v}, {w})")
        # tanh may land 1 ulp outside [-1, 1] (onnxruntime); keep the command inside the action range
        return min(max(v, C.V_MIN), C.V_MAX), min(max(w, C.W_MIN), C.W_MAX)

    @staticmethod
    def goal_reached(pose: Sequence[float], goal: Sequence[float]) -> bool:
        """delta < 0.3 m (eta_delta), as the simulator's goal check."""
        return goal_vector(pose, goal)[0] < C.ETA_DELTA

    def __repr__(self) -> str:
        return f"{type(self).__name__}({str(self.path)!r}, backend={self.backend!r})"
