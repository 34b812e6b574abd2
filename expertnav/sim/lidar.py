"""Lidar: ray casting against segments and circles, the 3-D channel model (eq 19), bagging.

Two kernels compute the same ranges: :func:`cast_numpy`, the vectorized reference over
(envs, beams, primitives), and :func:`cast_numba`, a compiled kernel that visits only the beams
inside each obstacle's angular span. Tests hold them equal to 1e-9 m. ``BatchSim``'s 'numba'
backend casts inside its fused step kernel instead (:func:`expertnav.sim.kernels.sense_step`,
the same ranges, with cheaper culling).

Heights: a beam of elevation e from a lidar mounted at height z0 is at height
z = z0 + d tan(e) at horizontal distance d. It returns from an obstacle face of height h when
0 <= z <= h; where z would drop below 0 it has hit the floor first, and floor returns are
dropped (eq 19). 2-D mode is the single channel e = 0, so obstacles lower than the mount
height are not seen; 3-D mode has 16 channels from -15 to +15 deg. The reported range is the
horizontal distance d, the min over the channels that return.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from expertnav.constants import MAX_RANGE, N_BAGS, N_BEAMS

try:  # the compiled kernel is optional at import time; the NumPy path is the reference
    import numba
except ImportError:  # pragma: no cover
    numba = None

#: beam angles relative to the heading, rad: centres of 1-deg bins over [-90, +90] deg
BEAM_ANGLES = np.deg2rad(-90.0 + 0.5 + np.arange(N_BEAMS))
BEAM_STEP = math.pi / N_BEAMS
#: VLP-16-like elevations, rad
VLP16_ELEVATIONS = np.deg2rad(np.linspace(-15.0, 15.0, 16))


def channel_slopes(mode: str) -> np.ndarray:
    """tan(elevation) of each channel: one flat channel in '2d', 16 in '3d'."""
    if mode == "2d":
        return np.zeros(1)
    if mode == "3d":
        return np.tan(VLP16_ELEVATIONS)
    raise ValueError(f"lidar mode must be '2d' or '3d', got {mode!r}")


def bag_scan(scan: np.ndarray, n_bags: int = N_BAGS) -> np.ndarray:
    """Bag a scan (..., B) into ``n_bags`` equal consecutive groups, each the min (section 5.3).

    NaN readings are skipped within their bag; a bag of only NaN is NaN.
    """
    scan = np.asarray(scan)
    n = scan.shape[-1]
    if n % n_bags:
        raise ValueError(f"a scan of {n} beams does not split into {n_bags} equal bags")
    bags = scan.reshape(*scan.shape[:-1], n_bags, n // n_bags)
    if np.isnan(bags).any():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return np.nanmin(bags, axis=-1)
    return bags.min(axis=-1)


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
        ok &= (t >= 0.0) & (t <= 1.0) & (d >= 0.0) & (d < max_range)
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


if numba is not None:

    @numba.njit(cache=True)
    def _visible_nb(d, h, z0, slopes):
        for k in range(slopes.shape[0]):
            z = z0 + d * slopes[k]
            if z >= 0.0 and z <= h:
                return True
        return False

    @numba.njit(cache=True)
    def _wrap(a):
        return math.atan2(math.sin(a), math.cos(a))

    @numba.njit(cache=True)
    def _beam_span(lo, span, angles0, step, nb):
        """Index range [i0, i1] of beams whose angle lies in [lo, lo + span] (rad, relative)."""
        i0 = int(math.floor((lo - angles0) / step)) - 1
        i1 = int(math.ceil((lo + span - angles0) / step)) + 1
        return i0, i1

    @numba.njit(cache=True)
    def _cast_nb(pose, segs, seg_h, circles, circ_h, z0, slopes, max_range, angles, out):
        n, nb = out.shape
        step = angles[1] - angles[0]
        a0 = angles[0]
        for e in range(n):
            px, py, yaw = pose[e, 0], pose[e, 1], pose[e, 2]
            ux = np.empty(nb)
            uy = np.empty(nb)
            for r in range(nb):
                ux[r] = math.cos(yaw + angles[r])
                uy[r] = math.sin(yaw + angles[r])
                out[e, r] = max_range
            for s in range(segs.shape[1]):
                x0, y0, x1, y1 = segs[e, s, 0], segs[e, s, 1], segs[e, s, 2], segs[e, s, 3]
                qx, qy = x0 - px, y0 - py
                sx, sy = x1 - x0, y1 - y0
                b0 = _wrap(math.atan2(qy, qx) - yaw)
                b1 = _wrap(math.atan2(y1 - py, x1 - px) - yaw)
                span = _wrap(b1 - b0)
                lo = b0
                if span < 0.0:
                    lo, span = b1, -span
                for shift in (-2.0 * math.pi, 0.0, 2.0 * math.pi):
                    i0, i1 = _beam_span(lo + shift, span, a0, step, nb)
                    if i1 < 0 or i0 >= nb:
                        continue
                    for r in range(max(i0, 0), min(i1, nb - 1) + 1):
                        den = ux[r] * sy - uy[r] * sx
                        if abs(den) <= 1e-12:
                            continue
                        d = (qx * sy - qy * sx) / den
                        t = (qx * uy[r] - qy * ux[r]) / den
                        if t >= 0.0 and t <= 1.0 and d >= 0.0 and d < out[e, r]:
                            if _visible_nb(d, seg_h[e, s], z0, slopes):
                                out[e, r] = d
            for c in range(circles.shape[1]):
                fx, fy, rad = circles[e, c, 0] - px, circles[e, c, 1] - py, circles[e, c, 2]
                cc = fx * fx + fy * fy - rad * rad
                if cc <= 0.0:
                    lo, span = -math.pi, 2.0 * math.pi
                else:
                    dist = math.sqrt(fx * fx + fy * fy)
                    half = math.asin(min(1.0, rad / dist))
                    lo = _wrap(math.atan2(fy, fx) - yaw) - half
                    span = 2.0 * half
                for shift in (-2.0 * math.pi, 0.0, 2.0 * math.pi):
                    i0, i1 = _beam_span(lo + shift, span, a0, step, nb)
                    if i1 < 0 or i0 >= nb:
                        continue
                    for r in range(max(i0, 0), min(i1, nb - 1) + 1):
                        b = ux[r] * fx + uy[r] * fy
                        if cc <= 0.0:
                            d = 0.0
                        else:
                            disc = b * b - cc
                            if disc < 0.0:
                                continue
                            d = b - math.sqrt(disc)
                            if d < 0.0:
                                continue
                        if d < out[e, r] and _visible_nb(d, circ_h[e, c], z0, slopes):
                            out[e, r] = d
        return out


def cast_numba(pose, segs, seg_h, circles, circ_h, z0: float, slopes: np.ndarray,
               max_range: float = MAX_RANGE, angles: np.ndarray = BEAM_ANGLES) -> np.ndarray:
    """Compiled ray cast; same arguments and result as :func:`cast_numpy`."""
    if numba is None:  # pragma: no cover
        return cast_numpy(pose, segs, seg_h, circles, circ_h, z0, slopes, max_range, angles)
    out = np.empty((pose.shape[0], angles.size))
    f = np.ascontiguousarray
    return _cast_nb(f(pose, dtype=np.float64), f(segs, dtype=np.float64), f(seg_h, dtype=np.float64),
                    f(circles, dtype=np.float64).reshape(pose.shape[0], -1, 3), f(circ_h, dtype=np.float64),
                    float(z0), f(slopes, dtype=np.float64), float(max_range), f(angles, dtype=np.float64), out)


KERNELS = {"numpy": cast_numpy, "numba": cast_numba}
