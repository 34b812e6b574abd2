"""A ROS 2 graph of its own for each test session: a ROS_DOMAIN_ID no other session on this machine
holds, discovery on localhost only, logs under the session's temporary folder.

The domain is chosen among 1..100 (FastDDS's ports for those stay below the ephemeral range) from
a random start, and held with an flock on ``$TMPDIR/expertnav-ros2-domain-<id>.lock`` for the whole
session, so that two test runs on one machine (CI beside a developer's run) never share a graph.
"""

from __future__ import annotations

import fcntl
import os
import random
import tempfile
from pathlib import Path

import pytest

from expertnav.deploy.ros2 import ros2_available


def _lock_domain():
    start = random.SystemRandom().randrange(100)
    for i in range(100):
        d = 1 + (start + i) % 100
        f = open(Path(tempfile.gettempdir()) / f"expertnav-ros2-domain-{d}.lock", "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        return d, f
    raise RuntimeError("every ROS_DOMAIN_ID in 1..100 is held by another expertnav test session")


@pytest.fixture(scope="session")
def ros2_env(tmp_path_factory):
    """The environment for this session's ROS 2 processes (also set in this process, for the
    in-process clients); skips without the ROS 2 wheels."""
    why = ros2_available()
    if why:
        pytest.skip(f"ROS 2 (rclpy) is not available: {why}")
    domain, lock = _lock_domain()
    logs = tmp_path_factory.mktemp("ros2_logs")
    env = {"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_STATIC_PEERS": "",
           "ROS_LOG_DIR": str(logs), "ROS_HOME": str(logs), "PYTHONUNBUFFERED": "1",
           "RCUTILS_LOGGING_BUFFERED_STREAM": "0"}
    mp = pytest.MonkeyPatch()
    for k, v in env.items():
        mp.setenv(k, v)
    mp.delenv("ROS_LOCALHOST_ONLY", raising=False)  # deprecated in Jazzy (the discovery range replaces it)
    try:
        yield dict(os.environ)
    finally:
        mp.undo()
        lock.close()
