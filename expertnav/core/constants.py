"""Constants fixed by the paper (Table 3) and its reading (docs/paper.md). Units: metres, seconds, radians."""

import math
import sys

import numpy as np

DT = 0.1  #: control step, s (10 Hz)
ROBOT_RADIUS = 0.25  #: Pioneer 3DX-like body radius, m
N_BEAMS = 180  #: lidar beams over [-90, +90) deg at 1 deg (lambda_delta)
BEAM_ANGLES_DEG = tuple(-90.0 + 0.5 + i for i in range(N_BEAMS))  #: beam centres, deg
FOV = math.pi  #: lidar field of view, rad
MAX_RANGE = 10.0  #: lidar max range, m
N_BAGS = 20  #: b, bags of 9 beams each (section 5.3)
ETA_DELTA = 0.3  #: goal reached when delta < eta_delta, m
ETA_L = 0.3  #: collision when l_min < eta_l, m
MAX_EPISODE_STEPS = 500
V_MAX, V_MIN = 1.0, 0.0  #: m/s
W_MAX, W_MIN = 1.0, -1.0  #: rad/s
R_GOAL = 100.0  #: r_g (eq 18)
R_COLLISION = -100.0  #: r_c (eq 18)
OBS_DIM = N_BAGS + 4  #: (20 bags, delta, theta, v_{t-1}, w_{t-1})  (eq 15)
ACT_DIM = 2

#: Table 3 of the paper: the human expert's feature coefficients.
PAPER_COEFFICIENTS = {"o_v": 0.6911, "o_w": 0.4445, "phi_v": 1.1073, "phi_w": 0.6615}


def action_to_command(a):
    """Map actor output a in (-1, 1)^2 to the executed command (v, w): v = (a0 + 1) / 2, w = a1.

    Works on NumPy arrays or torch tensors of shape (..., 2); returns the same type.
    """
    v = (a[..., 0] + 1.0) * 0.5
    w = a[..., 1]
    if isinstance(a, np.ndarray):
        return np.stack([v, w], axis=-1)
    return _array_namespace(a).stack([v, w], axis=-1)


def _array_namespace(a):
    """The library of array ``a`` (a torch tensor -> the torch module), without importing it: an
    array of it exists, so it is imported already. This module imports numpy only, for the robot
    runtime. An array with ``__array_namespace__`` (the Python array API) names its own."""
    ns = getattr(a, "__array_namespace__", None)
    if ns is not None:
        return ns()
    return sys.modules[type(a).__module__.partition(".")[0]]


def command_to_action(vw):
    """Inverse of :func:`action_to_command`: (v, w) in m/s, rad/s -> a in [-1, 1]^2."""
    vw = np.asarray(vw, dtype=np.float64)
    return np.stack([vw[..., 0] * 2.0 - 1.0, vw[..., 1]], axis=-1)
