"""Batched 2-D/3-D lidar navigation simulator (NumPy core, optional Numba kernel)."""

from expertnav.core.sim.core import BatchSim, StepResult, fixed_rows, unicycle, wrap_angle
from expertnav.core.sim.lidar import bag_scan

__all__ = ["BatchSim", "StepResult", "bag_scan", "fixed_rows", "unicycle", "wrap_angle"]
