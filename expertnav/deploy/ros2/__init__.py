"""ROS 2 bridge: the rclpy node (:mod:`expertnav.deploy.ros2.node`, ``expertnav ros2 run``), a thin
transport over the same :class:`~expertnav.deploy.ros.controller.Controller` as the ROS 1 node.

rclpy and the message packages come from the ROS 2 Jazzy wheels on PyPI (the ``ros2`` extra:
``pip install 'expertnav[ros2]'``; ``ros-jazzy-rclpy[fastrtps]``, ``ros-jazzy-sensor-msgs``,
``ros-jazzy-nav-msgs``, ``ros-jazzy-geometry-msgs``, ``ros-jazzy-std-msgs``), so no ROS install
or ``setup.bash`` is needed. Those wheels exist for Linux x86_64 and CPython 3.10-3.13 only; the
extra's requirements carry that marker, so elsewhere it installs without them and
:func:`import_rclpy` says why the node cannot start. A ROS 2 that is installed and sourced
(``/opt/ros/jazzy``) works as well: whatever ``import rclpy`` finds is used.

The wheels' ``ros_wheels_bootstrapper`` (a ``.pth`` file) re-executes the interpreter once at
start-up with ``LD_LIBRARY_PATH`` pointing at their shared libraries.
"""

from __future__ import annotations

import importlib

EXTRA = "ros2"
#: the messages the node uses (imported by :func:`ros2_available`)
MESSAGE_MODULES = ("sensor_msgs.msg", "nav_msgs.msg", "geometry_msgs.msg", "std_msgs.msg")
WHEELS_NOTE = "the ROS 2 Jazzy wheels exist for Linux x86_64 and CPython 3.10-3.13"


def import_rclpy():
    """Import and return ``rclpy`` with the message packages the node uses.

    Raises ModuleNotFoundError (``name`` ``"rclpy"``, or the missing message package) naming the
    ``ros2`` extra when it is not installed, and ImportError when it is installed but does not
    load (a shared library missing: a wheel for another platform, or ``python -S``)."""
    for mod in ("rclpy",) + MESSAGE_MODULES:
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as e:
            top = (e.name or "").partition(".")[0]
            if top == mod.partition(".")[0]:
                raise ModuleNotFoundError(
                    f"{top} is not installed: pip install 'expertnav[{EXTRA}]' ({WHEELS_NOTE}), or source a "
                    f"ROS 2 install", name=top) from None
            raise ImportError(f"{mod} does not load ({e}); reinstall the {EXTRA} extra "
                              f"(pip install 'expertnav[{EXTRA}]'; {WHEELS_NOTE})") from None
        except ImportError as e:
            raise ImportError(f"{mod} is installed but does not load ({e}); reinstall the {EXTRA} extra "
                              f"(pip install 'expertnav[{EXTRA}]'; {WHEELS_NOTE})") from None
    return importlib.import_module("rclpy")


def ros2_available() -> str:
    """'' when rclpy and the node's message packages import, else the reason they do not."""
    try:
        import_rclpy()
    except ImportError as e:
        return str(e)
    return ""


__all__ = ["import_rclpy", "ros2_available", "EXTRA", "MESSAGE_MODULES"]
