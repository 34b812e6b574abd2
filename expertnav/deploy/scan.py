"""Bin a real lidar scan (ROS ``sensor_msgs/LaserScan``) into the simulator's 180 front beams.

Used by the ROS bag importer (:mod:`expertnav.method.demos.rosbag`) and by the robot runtime, so a real
robot's observation matches the simulated one: 180 beams of 1 deg centred at -89.5 .. +89.5 deg
(``constants.BEAM_ANGLES_DEG``), each the min of the raw readings whose angle falls in its bin.

Conventions (documented in ``docs/demos.md``):

- Reading i has angle ``angle_min + i * angle_increment`` (any sign of the increment, any
  start; angles are wrapped to [-180, 180) deg, so a 0..360 deg scan works). The scan frame is
  taken as the robot frame (x forward, angles counter-clockwise).
- Bin k covers [-90 + k, -89 + k) deg; a reading exactly at +90 deg belongs to bin 179. Edges have
  a 1e-3 deg tolerance so that readings on integer degrees land in the bin they start even when
  their angle went through the message's float32 ``angle_min`` and ``angle_increment``.
- ROS REP 117: +inf (no return) -> the max range 10 m; -inf (too close to measure) -> 0 m; NaN
  (invalid) -> skipped. Finite readings above ``range_max`` are treated as no return (10 m) by
  default (``over_range_free``; the robot runtime reads them as invalid, as the LaserScan message
  says, unless told otherwise); finite readings below ``range_min`` (or negative) are invalid and
  skipped. All values are clipped to [0, 10] m.
- A bin with no valid reading (sparser sensor, narrower field of view, only NaN) takes the value
  of the nearest bin that has one (by angle; a tie takes the smaller range, the safer side). A
  scan with no valid reading in the front 180 deg raises ``ValueError``.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from expertnav.core.constants import MAX_RANGE, N_BEAMS

_EDGE_TOL_DEG = 1e-3  #: bin-edge tolerance, deg (absorbs float32 angle_min and angle_increment)


def valid_readings(r: np.ndarray, range_min: Optional[float] = None, range_max: Optional[float] = None,
                   over_range_free: bool = True) -> np.ndarray:
    """(R,) True for the readings that are measurements: not NaN, not a negative finite number, not
    finite below ``range_min``, and (unless ``over_range_free``) not finite above ``range_max``;
    +-inf are REP 117 readings (no return, too close)."""
    finite = np.isfinite(r)
    valid = ~np.isnan(r) & ~(finite & (r < 0))
    if range_min is not None and math.isfinite(range_min):
        valid &= ~(finite & (r < range_min))
    if not over_range_free and range_max is not None and math.isfinite(range_max):
        valid &= ~(finite & (r > range_max))
    return valid


def bin_readings(ranges: np.ndarray, angle_min: float, angle_increment: float, range_max: Optional[float] = None,
                 range_min: Optional[float] = None, over_range_free: bool = True) -> np.ndarray:
    """Raw readings (R,) at ``angle_min + i * angle_increment`` (rad) -> (180,) float64 ranges, m,
    NaN in a bin without a valid reading (no filling).

    ``range_max`` / ``range_min`` (m) are the sensor's limits from the message (optional). A finite
    reading above ``range_max`` is no return (10 m) with ``over_range_free``, else invalid (skipped).
    """
    r = np.asarray(ranges, dtype=np.float64).reshape(-1)
    if not math.isfinite(angle_min) or not math.isfinite(angle_increment) or angle_increment == 0:
        raise ValueError(f"bin_scan: need finite angle_min and non-zero angle_increment, got "
                         f"{angle_min!r}, {angle_increment!r}")
    ang = np.degrees(angle_min + np.arange(r.size) * angle_increment)
    ang = np.mod(ang + 180.0, 360.0) - 180.0  # [-180, 180)
    k = np.floor(ang + 90.0 + _EDGE_TOL_DEG).astype(np.int64)
    k[(k == N_BEAMS) & (ang <= 90.0 + _EDGE_TOL_DEG)] = N_BEAMS - 1  # exactly +90 deg

    val = r.copy()
    no_return = np.isposinf(val)
    if over_range_free and range_max is not None and math.isfinite(range_max):
        no_return |= np.isfinite(r) & (r > range_max)
    val[no_return] = MAX_RANGE
    val[np.isneginf(val)] = 0.0
    valid = valid_readings(r, range_min, range_max, over_range_free) & (k >= 0) & (k < N_BEAMS)
    val = np.clip(val, 0.0, MAX_RANGE)

    out = np.full(N_BEAMS, np.inf)
    np.minimum.at(out, k[valid], val[valid])
    out[np.isinf(out)] = np.nan  # values are clipped to [0, 10]: inf only marks an empty bin
    return out


def bin_scan(ranges: np.ndarray, angle_min: float, angle_increment: float, range_max: Optional[float] = None,
             range_min: Optional[float] = None, over_range_free: bool = True) -> np.ndarray:
    """:func:`bin_readings` with every empty bin filled from its nearest neighbour: (180,) m.

    Raises ValueError when no bin has a valid reading.
    """
    out = bin_readings(ranges, angle_min, angle_increment, range_max, range_min, over_range_free)
    return fill_empty_bins(out)


def fill_empty_bins(out: np.ndarray) -> np.ndarray:
    """(180,) bins with NaN where empty -> every empty bin takes its nearest filled bin's value."""
    have = ~np.isnan(out)
    if not have.any():
        raise ValueError("bin_scan: no valid reading in the front 180 deg")
    if not have.all():
        out = _fill_nearest(out, have)
    return out


def longest_gap(have: np.ndarray) -> int:
    """Length (bins) of the longest run of empty bins between the first and last filled ones."""
    idx = np.flatnonzero(have)
    return int(np.diff(idx).max()) - 1 if idx.size > 1 else 0


def _fill_nearest(out: np.ndarray, have: np.ndarray) -> np.ndarray:
    """Empty bins take the nearest filled bin's value (tie: the smaller range). Vectorized."""
    idx = np.flatnonzero(have)
    pos = np.searchsorted(idx, np.arange(out.size))
    left = idx[np.clip(pos - 1, 0, idx.size - 1)]
    right = idx[np.clip(pos, 0, idx.size - 1)]
    bins = np.arange(out.size)
    dl = np.where(left <= bins, bins - left, np.iinfo(np.int64).max)
    dr = np.where(right >= bins, right - bins, np.iinfo(np.int64).max)
    vl, vr = out[left], out[right]
    fill = np.where(dl < dr, vl, np.where(dr < dl, vr, np.minimum(vl, vr)))
    return np.where(have, out, fill)
