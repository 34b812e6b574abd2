"""The observation of eq 15 from a 180-beam scan and a pose: the bags, delta and theta (numpy only).

Shared by the simulator (:mod:`expertnav.core.sim`) and the robot runtime
(:mod:`expertnav.deploy.runtime`), which must build the observation the same way, bit for bit,
without importing the simulator's kernels (numba).
"""

from __future__ import annotations

import warnings

import numpy as np

from expertnav.core.constants import N_BAGS


def wrap_angle(x):
    """Wrap angles to (-pi, pi]."""
    r = np.pi - np.mod(np.pi - x, 2.0 * np.pi)
    # np.mod rounds a tiny negative up to 2 pi (x just above pi + 2 k pi): that -pi is pi
    return np.where(r == -np.pi, np.pi, r)[()]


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
