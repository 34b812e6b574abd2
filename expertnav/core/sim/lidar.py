"""Lidar: ray casting against segments and circles, the 3-D channel model (eq 19), bagging.

:func:`cast_numpy` is the vectorized reference over (envs, beams, primitives); the simulator's
default 'numba' backend runs the same model inside its fused step
(:func:`expertnav.core.sim.kernels.sense_step`, which visits only the beams inside each obstacle's
angular span). Tests hold the two equal to 1e-9 m.

Heights: a beam of elevation e from a lidar mounted at height z0 is at height
z = z0 + d tan(e) at horizontal distance d. It returns from an obstacle face of height h when
0 <= z <= h; where z would drop below 0 it has hit the floor first, and floor returns are
dropped (eq 19). 2-D mode is the single channel e = 0, so obstacles lower than the mount
height are not seen; 3-D mode has 16 channels from -15 to +15 deg. The reported range is the
horizontal distance d, the min over the channels that return.
"""

from __future__ import annotations

import math

import numpy as np

from expertnav.core.constants import MAX_RANGE, N_BEAMS
from expertnav.core.obs import bag_scan  # noqa: F401  (re-exported; numpy only, shared with the runtime)

#: beam angles relative to the heading, rad: centres of 1-deg bins over [-90, +90] deg
BEAM_ANGLES = np.deg2rad(-90.0 + 0.5 + np.arange(N_BEAMS))
BEAM_STEP = math.pi / N_BEAMS
#: slack on a segment's parameter t in [0, 1]: a beam through a vertex two edges share (which
#: rounding may put just past the end of both) hits them
T_SLACK = 1e-10
T_HI = 1.0 + T_SLACK
#: VLP-16-like elevations, rad
VLP16_ELEVATIONS = np.deg2rad(np.linspace(-15.0, 15.0, 16))


def channel_slopes(mode: str) -> np.ndarray:
    """tan(elevation) of each channel: one flat channel in '2d', 16 in '3d'."""
    if mode == "2d":
        return np.zeros(1)
    if mode == "3d":
        return np.tan(VLP16_ELEVATIONS)
    raise ValueError(f"lidar mode must be '2d' or '3d', got {mode!r}")


def _visible(d: np.ndarray, h: np.ndarray, z0: float, slopes: np.ndarray) -> np.ndarray:
    """True where some channel's beam at horizontal distance d is between floor and height h."""
    z = z0 + d[..., None] * slopes  # (..., channels)
    return ((z >= 0.0) & (z <= h[..., None])).any(axis=-1)


def cast_numpy(pose, segs, seg_h, circles, circ_h, z0: float, slopes: np.ndarray,
               max_range: float = MAX_RANGE, angles: np.ndarray = BEAM_ANGLES) -> np.ndarray:
    """Reference ray cast. pose (N, 3); segs (N, S, 4); seg_h (N, S); circles (N, C, 3);
    circ_h (N, C). Returns horizontal ranges (N, beams), capped at ``max_range``."""
    n = pose.shape[0]
    px, py = pose[:, 0, None, None], pose[:, 1, None, None]
    ang = pose[:, 2, None] + angles[None, :]
    ux, uy = np.cos(ang)[:, :, None], np.sin(ang)[:, :, None]  # (N, R, 1)
    out = np.full((n, angles.size), max_range)
    if segs.shape[1]:
        qx, qy = segs[:, None, :, 0] - px, segs[:, None, :, 1] - py  # (N, 1, S)
        sx, sy = segs[:, None, :, 2] - segs[:, None, :, 0], segs[:, None, :, 3] - segs[:, None, :, 1]
        den = ux * sy - uy * sx  # (N, R, S)
        ok = np.abs(den) > 1e-12
        den = np.where(ok, den, 1.0)
        d = (qx * sy - qy * sx) / den
        t = (qx * uy - qy * ux) / den
        ok &= (t >= -T_SLACK) & (t <= T_HI) & (d >= 0.0) & (d < max_range)
        ok &= _visible(d, np.broadcast_to(seg_h[:, None, :], d.shape), z0, slopes)
        out = np.minimum(out, np.where(ok, d, max_range).min(axis=2))
    if circles.shape[1]:
        fx, fy = circles[:, None, :, 0] - px, circles[:, None, :, 1] - py  # (N, 1, C)
        b = ux * fx + uy * fy  # (N, R, C)
        c = fx * fx + fy * fy - circles[:, None, :, 2] ** 2
        disc = b * b - c
        inside = c <= 0.0
        d = np.where(inside, 0.0, b - np.sqrt(np.maximum(disc, 0.0)))
        ok = inside | ((disc >= 0.0) & (d >= 0.0))
        ok &= d < max_range
        ok &= _visible(d, np.broadcast_to(circ_h[:, None, :], d.shape), z0, slopes)
        out = np.minimum(out, np.where(ok, d, max_range).min(axis=2))
    return out


