"""Convert a real robot's ROS bag into a demonstration file (``source: rosbag``).

Reads a ROS 1 bag (``.bag``) or a ROS 2 bag (its folder, a ``.db3`` or an ``.mcap`` file) with
the `rosbags <https://gitlab.com/ternaris/rosbags>`_ package (no ROS install needed). Topics:
``sensor_msgs/LaserScan`` (scan), ``nav_msgs/Odometry`` (pose) and ``geometry_msgs/Twist`` or
``TwistStamped`` (the executed command). See ``docs/demos.md`` for the conventions:

- Time base: the bag's record (receive) timestamps, the same clock for all three topics.
- Resampling at dt = 0.1 s by zero-order hold: tick k is at t0 + k dt, where t0 is the first
  time all three topics have a message; each tick takes the latest message of each topic at or
  before it. Ticks run to the earlier of the last scan and the last odometry message: the last
  command is held past its own last message (teleop_twist_keyboard publishes only on key presses).
- Commands are clipped to the simulator's v in [0, 1] m/s, w in [-1, 1] rad/s (``meta["clipped"]``
  counts the samples changed, ``meta["raw_range"]`` holds the raw range), and the ticks before
  the first command other than (0, 0) are dropped, as teleop records no idle start
  (``meta["idle_ticks_dropped"]``).
- Scans are binned to the simulator's 180 x 1 deg beams by :func:`expertnav.deploy.scan.bin_scan`.
- The goal defaults to the last odometry position. The trajectory is cut where delta first drops
  below eta_delta = 0.3 m: that tick is left out, so the last sample is the state whose command
  reached the goal (as in simulated demos, :mod:`expertnav.method.demos.record`); the state of that
  tick is kept in ``meta["final"]`` (pose, scan, lidar, l_min, delta, theta).
"""

from __future__ import annotations

import contextlib
import math
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from expertnav.core.constants import DT, ETA_DELTA, V_MAX, V_MIN, W_MAX, W_MIN
from expertnav.method.demos.io import write_demo
from expertnav.method.demos.schema import Demo, DemoError
from expertnav.deploy.scan import bin_scan

_DT_NS = int(round(DT * 1e9))
#: The message types each topic may have (rosbags' names; a ROS 1 bag's ``nav_msgs/Odometry`` reads the same).
MSGTYPES = {"scan": ("sensor_msgs/msg/LaserScan",), "odom": ("nav_msgs/msg/Odometry",),
            "cmd": ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped")}


def _yaw(q) -> float:
    """Yaw (rad) of a geometry_msgs/Quaternion."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _twist(msg):
    """A Twist from Twist or TwistStamped."""
    return msg.twist if hasattr(msg, "twist") and not hasattr(msg, "linear") else msg


def _unreadable(bag: Path, reason: str | BaseException) -> DemoError:
    """The one error for a path that exists but cannot be read as a bag (corrupt, truncated, not a bag)."""
    if isinstance(reason, BaseException):  # rosbags' messages say it; name the type of any other error
        text = str(reason).strip()
        if not text or not type(reason).__module__.startswith("rosbags"):
            text = f"{type(reason).__name__}: {text}".rstrip(": ")
        reason = text
    return DemoError(f"{bag}: not a readable ROS 1 or ROS 2 bag: {reason}", path=bag)


def _open_reader(bag: Path, store):
    """An open rosbags ``AnyReader`` on ``bag``; what it raises on a bad file becomes :func:`_unreadable`."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore

    if bag.is_dir() and not (bag / "metadata.yaml").is_file():
        raise _unreadable(bag, "a ROS 2 bag folder holds a metadata.yaml, and this folder has none")
    try:
        reader = AnyReader([bag], default_typestore=get_typestore(store))
        reader.open()
    except Exception as e:  # rosbags' own errors, and struct / sqlite / decoding / OS errors from its readers
        raise _unreadable(bag, e) from e
    return reader


def _messages(reader, conns, bag: Path):
    """(connection, record time ns, message) of ``conns``; a damaged record becomes :func:`_unreadable`."""
    it = reader.messages(connections=conns)
    while True:
        try:
            item = next(it, None)
            if item is None:
                return
            conn, t_ns, raw = item
            msg = reader.deserialize(raw, conn.msgtype)
        except Exception as e:
            raise _unreadable(bag, e) from e
        yield conn, t_ns, msg


def read_bag(bag: str | Path, scan_topic: str = "/scan", odom_topic: str = "/odom",
             cmd_topic: str = "/cmd_vel") -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Read the three topics: ``{"scan": (t_ns (S,), scans (S,180)), "odom": (t_ns, (O,3) x y yaw),
    "cmd": (t_ns, (C,2) v w)}`` sorted by record time. Raises FileNotFoundError for a missing path,
    DemoError for a file or folder that is not a readable bag ("not a readable ROS 1 or ROS 2 bag:
    ...": corrupt, truncated, an empty folder), for missing topics and for a topic of another
    message type than :data:`MSGTYPES` allows."""
    from rosbags.typesys import Stores

    bag = Path(bag)
    if not bag.exists():
        raise FileNotFoundError(f"bag {bag} does not exist")
    store = Stores.ROS1_NOETIC if bag.suffix == ".bag" else Stores.ROS2_HUMBLE
    topics = {"scan": scan_topic, "odom": odom_topic, "cmd": cmd_topic}
    data: dict[str, tuple[list, list]] = {k: ([], []) for k in topics}
    with contextlib.closing(_open_reader(bag, store)) as reader:
        present = {c.topic for c in reader.connections}
        missing = [f"{k} topic {t!r}" for k, t in topics.items() if t not in present]
        if missing:
            raise DemoError(f"{bag}: missing {', '.join(missing)}; the bag has {sorted(present)}", path=bag)
        by_topic = {t: k for k, t in topics.items()}
        conns = [c for c in reader.connections if c.topic in by_topic]
        wrong = [f"{by_topic[c.topic]} topic {c.topic!r} has type {c.msgtype}, expected "
                 f"{' or '.join(MSGTYPES[by_topic[c.topic]])}"
                 for c in conns if c.msgtype not in MSGTYPES[by_topic[c.topic]]]
        if wrong:
            raise DemoError(f"{bag}: {'; '.join(dict.fromkeys(wrong))}", path=bag)
        for conn, t_ns, msg in _messages(reader, conns, bag):
            kind = by_topic[conn.topic]
            if kind == "scan":
                try:
                    val = bin_scan(np.asarray(msg.ranges), msg.angle_min, msg.angle_increment,
                                   range_max=msg.range_max, range_min=msg.range_min)
                except ValueError:
                    continue  # a scan without a single valid front reading: the held one stays
            elif kind == "odom":
                p = msg.pose.pose
                val = np.array([p.position.x, p.position.y, _yaw(p.orientation)])
            else:
                tw = _twist(msg)
                val = np.array([tw.linear.x, tw.angular.z])
            data[kind][0].append(int(t_ns))
            data[kind][1].append(val)
    out = {}
    for k, (ts, vals) in data.items():
        if not ts:
            raise DemoError(f"{bag}: no usable message on {k} topic {topics[k]!r}", path=bag)
        t = np.asarray(ts, dtype=np.int64)
        order = np.argsort(t, kind="stable")
        out[k] = (t[order], np.asarray(vals, dtype=np.float64)[order])
    return out


def resample(streams: dict[str, tuple[np.ndarray, np.ndarray]], dt_ns: int = _DT_NS, held: Sequence[str] = ("cmd",),
             where: str | Path = "streams") -> dict[str, np.ndarray]:
    """Zero-order hold of each stream at ticks t0 + k dt_ns (t0 = first time all have a message)
    up to the last message of the streams not in ``held`` (those hold their last value past it).

    Returns ``{"t_ns": (T,), "scan": (T,180), "odom": (T,3), "cmd": (T,2)}``; a DemoError naming
    ``where`` and each stream's time range if there is no such tick.
    """
    t0 = max(int(t[0]) for t, _ in streams.values())
    t1 = min(int(t[-1]) for k, (t, _) in streams.items() if k not in held)
    if t1 < t0:
        first = min(int(t[0]) for t, _ in streams.values())
        spans = ", ".join(f"{k} {(t[0] - first) / 1e9:.2f}-{(t[-1] - first) / 1e9:.2f} s"
                          for k, (t, _) in streams.items())
        raise DemoError(f"{where}: the topics share no time ({spans}, from the first message; "
                        f"{' and '.join(held) or 'none'} held past its last): nothing to resample", path=where)
    ticks = t0 + np.arange((t1 - t0) // dt_ns + 1, dtype=np.int64) * dt_ns
    out: dict[str, np.ndarray] = {"t_ns": ticks}
    for k, (t, vals) in streams.items():
        idx = np.searchsorted(t, ticks, side="right") - 1
        out[k] = vals[idx]
    return out


def _commands(bag: Path, cmd: np.ndarray) -> tuple[int, np.ndarray]:
    """(number of leading idle ticks, the commands clipped to the simulator's limits)."""
    vw = np.clip(cmd, [V_MIN, W_MIN], [V_MAX, W_MAX])  # as the simulator and the recorder clip
    moving = (vw[:, 0] > 0) | (vw[:, 1] != 0)  # teleop's test: (0, 0) or reverse only is idle
    if not moving.any():
        raise DemoError(f"{bag}: every command is (0, 0) (after clipping v to [{V_MIN}, {V_MAX}]): "
                        "the robot is never driven", path=bag)
    return int(np.argmax(moving)), vw


def _command_meta(raw: np.ndarray, vw: np.ndarray, idle: int) -> dict:
    """What the import did to the commands of the kept samples: raw (n,2), clipped (n,2)."""
    changed = raw != vw
    return {"idle_ticks_dropped": idle, "clipped": {"v": int(changed[:, 0].sum()), "w": int(changed[:, 1].sum())},
            "raw_range": {k: [float(raw[:, j].min()), float(raw[:, j].max())] for j, k in enumerate("vw")}}


def import_bag(bag: str | Path, out: str | Path, goal: Optional[Sequence[float]] = None, scan_topic: str = "/scan",
               odom_topic: str = "/odom", cmd_topic: str = "/cmd_vel", world: str = "real",
               overwrite: bool = False) -> Path:
    """Convert ``bag`` into one demonstration JSON file and return its path.

    ``out``: a ``.json`` file path, or a folder (the file is then ``<bag name>.json`` in it); an
    existing file is refused (FileExistsError, before the bag is read) unless ``overwrite``.
    ``goal``: [x, y] in the odometry frame, m (default: the last odometry position).
    """
    bag, out = Path(bag), Path(out)
    if not bag.exists():
        raise FileNotFoundError(f"bag {bag} does not exist")
    path = out if out.suffix == ".json" else out / f"{bag.stem if bag.is_file() else bag.name}.json"
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} already exists; pass --overwrite to replace it")
    streams = read_bag(bag, scan_topic=scan_topic, odom_topic=odom_topic, cmd_topic=cmd_topic)
    if goal is None:
        goal = streams["odom"][1][-1, :2]
    goal_a = np.asarray(goal, dtype=np.float64).reshape(-1)
    if goal_a.size != 2 or not np.isfinite(goal_a).all():
        raise DemoError(f"{bag}: goal must be two finite numbers X,Y, got {goal!r}", path=bag)
    r = resample(streams, where=bag)
    idle, vw = _commands(bag, r["cmd"])
    pose, scan, vw, raw = r["odom"][idle:], r["scan"][idle:], vw[idle:], r["cmd"][idle:]
    delta = np.hypot(goal_a[0] - pose[:, 0], goal_a[1] - pose[:, 1])
    reached = np.flatnonzero(delta < ETA_DELTA)
    if reached.size == 0:
        raise DemoError(f"{bag}: the robot never comes within {ETA_DELTA} m of the goal {goal_a.tolist()} "
                        f"(closest {delta.min():.3f} m)", path=bag)
    n = int(reached[0])
    if n == 0:
        raise DemoError(f"{bag}: the robot starts within {ETA_DELTA} m of the goal {goal_a.tolist()}; "
                        "nothing to record (give --goal X,Y)", path=bag)
    final = Demo.from_arrays(world=world, source="rosbag", goal=goal_a, pose=pose[n:n + 1], scan=scan[n:n + 1],
                             v=vw[n:n + 1, 0], w=vw[n:n + 1, 1]).samples[0].to_dict()
    meta = {"bag": bag.name, "topics": {"scan": scan_topic, "odom": odom_topic, "cmd": cmd_topic},
            "t0_ns": int(r["t_ns"][idle]), "time_base": "bag record time", "resampling": "zero-order hold",
            **_command_meta(raw[:n], vw[:n], idle),
            "final": {k: final[k] for k in ("pose", "scan", "lidar", "l_min", "delta", "theta")}}
    demo = Demo.from_arrays(world=world, source="rosbag", goal=goal_a, pose=pose[:n], scan=scan[:n],
                            v=vw[:n, 0], w=vw[:n, 1], world_seed=None, layout=(), t=np.arange(n) * DT, dt=DT, meta=meta)
    return write_demo(demo, path)
