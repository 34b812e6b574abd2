"""ROS 1 bridge: a thin transport over :mod:`expertnav.deploy.runtime`.

- :mod:`expertnav.deploy.ros.controller`: :class:`~expertnav.deploy.ros.controller.Controller`, pure Python
  (no ROS): the latest scan, odometry and goal, staleness, goal latching, the policy call.
- :mod:`expertnav.deploy.ros.node`: ``run_node(policy, rate=10.0, stale_s=0.5)``, the rospy node
  (``expertnav ros run --policy P``) that only converts messages.

rospy comes from Debian's packages (bookworm: ``python3-rospy python3-rosmaster
python3-sensor-msgs python3-nav-msgs python3-geometry-msgs python3-std-msgs``; ``.ci/ros_setup.sh``
installs them), so it lives in the system Python's ``/usr/lib/python3/dist-packages``, which a
virtual environment does not see. :func:`import_rospy` imports rospy and, if that fails, *appends*
that folder to ``sys.path`` and tries again: appended last, it can never shadow the venv's own
numpy, torch or yaml. (Putting it on ``PYTHONPATH`` instead would put it *before* the venv's
site-packages; don't.) The folder's pure-Python ROS modules work with any Python 3.11 build.
"""

from __future__ import annotations

import importlib
import os
import sys

DEBIAN_DIST_PACKAGES = "/usr/lib/python3/dist-packages"
DEBIAN_PACKAGES = ("python3-rospy", "python3-rosmaster", "python3-sensor-msgs", "python3-nav-msgs",
                   "python3-geometry-msgs", "python3-std-msgs")


def import_rospy():
    """Import and return ``rospy`` (and make the message packages importable); see the module doc.

    Raises ImportError with the install hint when ROS 1 is not installed.
    """
    try:
        return importlib.import_module("rospy")
    except ImportError:
        pass
    if os.path.isdir(DEBIAN_DIST_PACKAGES) and DEBIAN_DIST_PACKAGES not in sys.path:
        sys.path.append(DEBIAN_DIST_PACKAGES)
        importlib.invalidate_caches()
    try:
        return importlib.import_module("rospy")
    except ImportError as e:
        raise ImportError(
            f"rospy is not importable ({e}); on Debian bookworm install it with "
            f"`apt-get install {' '.join(DEBIAN_PACKAGES)}` (or run .ci/ros_setup.sh)") from None


def ros_available() -> bool:
    """True when rospy and the message packages this bridge uses can be imported."""
    try:
        import_rospy()
        for m in ("sensor_msgs.msg", "nav_msgs.msg", "geometry_msgs.msg", "std_msgs.msg"):
            importlib.import_module(m)
    except ImportError:
        return False
    return True


__all__ = ["import_rospy", "ros_available", "DEBIAN_PACKAGES", "DEBIAN_DIST_PACKAGES"]
