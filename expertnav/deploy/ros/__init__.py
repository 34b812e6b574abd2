"""ROS 1 bridge: a thin transport over :mod:`expertnav.deploy.runtime`.

- :mod:`expertnav.deploy.ros.controller`: :class:`~expertnav.deploy.ros.controller.Controller`, pure Python
  (no ROS): the latest scan, odometry and goal, staleness, goal latching, the policy call, and the
  message conversions and stop gate that the ROS 1 and ROS 2 nodes share.
- :mod:`expertnav.deploy.ros.node`: ``run_node(policy, rate=10.0, stale_s=0.5)``, the rospy node
  (``expertnav ros run --policy P``) that only converts messages.

rospy comes from Debian's packages (bookworm: ``python3-rospy python3-rosmaster
python3-sensor-msgs python3-nav-msgs python3-geometry-msgs python3-std-msgs``; ``.ci/ros_setup.sh``
installs them), so it lives in the system Python's ``/usr/lib/python3/dist-packages``, which a
virtual environment does not see. :func:`import_rospy` imports rospy and, if that fails, *appends*
that folder to ``sys.path`` and tries again: appended last, it can never shadow the venv's own
numpy, torch or yaml. (Putting it on ``PYTHONPATH`` instead would put it *before* the venv's
site-packages; don't.) The folder's pure-Python ROS modules work with any Python 3.11 build.

The ROS 2 wheels of the ``ros2`` extra install message packages of the same names
(``std_msgs``, ``sensor_msgs``, ``geometry_msgs``, ``nav_msgs``, ``rosgraph_msgs``) into the
venv, where they would win over Debian's appended folder and break rospy (``cannot import name
'Log' from 'rosgraph_msgs.msg'``). So when :func:`import_rospy` appends the folder it also puts a
finder first on ``sys.meta_path`` that takes the ROS 1 message packages (the folder's packages
with a ``msg`` or ``srv`` subpackage) from Debian's folder alone. A process holds either ROS 1 or
ROS 2 messages, never both: ROS 2 messages already imported are an ImportError here.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import os
import sys

DEBIAN_DIST_PACKAGES = "/usr/lib/python3/dist-packages"
DEBIAN_PACKAGES = ("python3-rospy", "python3-rosmaster", "python3-sensor-msgs", "python3-nav-msgs",
                   "python3-geometry-msgs", "python3-std-msgs")


def ros1_message_packages(folder: str = DEBIAN_DIST_PACKAGES) -> frozenset[str]:
    """The top-level packages of ``folder`` that are ROS message packages (a ``msg`` or ``srv``
    subpackage: genpy's layout)."""
    try:
        names = os.listdir(folder)
    except OSError:
        return frozenset()
    return frozenset(n for n in names if n.isidentifier() and any(
        os.path.isfile(os.path.join(folder, n, sub, "__init__.py")) for sub in ("msg", "srv")))


class _FromFolder(importlib.abc.MetaPathFinder):
    """Finds the top-level packages ``names`` in ``folder`` only (their submodules follow)."""

    def __init__(self, folder: str, names: frozenset[str]) -> None:
        self.folder, self.names = folder, names

    def find_spec(self, fullname, path=None, target=None):
        if fullname in self.names:
            return importlib.machinery.PathFinder.find_spec(fullname, [self.folder])
        return None


def _prefer_debian_messages() -> None:
    """Put a :class:`_FromFolder` for Debian's ROS 1 message packages first on ``sys.meta_path``
    (once); ImportError if a same-named package from elsewhere (ROS 2's) is already imported."""
    if any(isinstance(f, _FromFolder) for f in sys.meta_path):
        return
    names = ros1_message_packages()
    clash = sorted(n for n in names if n in sys.modules and not os.path.abspath(
        getattr(sys.modules[n], "__file__", None) or "").startswith(DEBIAN_DIST_PACKAGES + os.sep))
    if clash:
        raise ImportError(f"this process already imported {', '.join(clash)} from another ROS (ROS 2's "
                          f"{sys.modules[clash[0]].__file__}); ROS 1 and ROS 2 messages cannot share a process")
    sys.meta_path.insert(0, _FromFolder(DEBIAN_DIST_PACKAGES, names))
    importlib.invalidate_caches()


def import_rospy():
    """Import and return ``rospy`` (and make the message packages importable); see the module doc.

    Raises ImportError with the install hint when ROS 1 is not installed.
    """
    try:
        return importlib.import_module("rospy")
    except ImportError:
        pass
    if os.path.isdir(DEBIAN_DIST_PACKAGES):
        if DEBIAN_DIST_PACKAGES not in sys.path:
            sys.path.append(DEBIAN_DIST_PACKAGES)
        _prefer_debian_messages()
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


__all__ = ["import_rospy", "ros_available", "ros1_message_packages", "DEBIAN_PACKAGES", "DEBIAN_DIST_PACKAGES"]
