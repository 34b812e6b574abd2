"""ROS 2 bag writers other than the reader's (rosbags), for the bag importer's tests.

- :func:`write_mcap`: an ``.mcap`` file by ``mcap_ros2.writer`` (mcap-ros2-support, the MCAP
  project's own ROS 2 writer and CDR encoder), with the message definitions below as its schemas,
  as ``ros2 bag record -s mcap`` writes them (profile ros2, ``ros2msg`` schemas, ``cdr`` messages).
- :func:`write_db3`: a ``.db3`` file in rosbag2's sqlite3 layout (schema version 4, Jazzy's:
  tables schema, metadata, topics, message_definitions, messages) written with Python's sqlite3;
  messages serialized by rclpy (``rclpy.serialization.serialize_message``: the ROS 2 type
  support's CDR, what rosbag2 stores) where the ROS 2 wheels are installed, else by rosbags' CDR
  serializer (then only the file layout is independent of the reader).

Messages come in as rosbags objects (``typestore.types[...]``) and are converted field by field.
"""

from __future__ import annotations

import importlib
import importlib.util
import re
import sqlite3
from pathlib import Path

import numpy as np

#: .msg definitions (fields only) of the types the tests write, keyed by their ROS 2 names
MSG = {
    "builtin_interfaces/msg/Time": "int32 sec\nuint32 nanosec",
    "std_msgs/msg/Header": "builtin_interfaces/Time stamp\nstring frame_id",
    "geometry_msgs/msg/Vector3": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/msg/Point": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/msg/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1",
    "geometry_msgs/msg/Pose": "Point position\nQuaternion orientation",
    "geometry_msgs/msg/PoseStamped": "std_msgs/Header header\nPose pose",
    "geometry_msgs/msg/PoseWithCovariance": "Pose pose\nfloat64[36] covariance",
    "geometry_msgs/msg/Twist": "Vector3 linear\nVector3 angular",
    "geometry_msgs/msg/TwistStamped": "std_msgs/Header header\nTwist twist",
    "geometry_msgs/msg/TwistWithCovariance": "Twist twist\nfloat64[36] covariance",
    "nav_msgs/msg/Odometry": ("std_msgs/Header header\nstring child_frame_id\n"
                              "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist"),
    "sensor_msgs/msg/LaserScan": ("std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\n"
                                  "float32 angle_increment\nfloat32 time_increment\nfloat32 scan_time\n"
                                  "float32 range_min\nfloat32 range_max\nfloat32[] ranges\nfloat32[] intensities"),
}
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
               "int64", "uint64", "string", "wstring"}


def _deps(typename: str) -> list[str]:
    """The types ``typename``'s fields use, recursively, in first-use order (ROS 2 names)."""
    out: list[str] = []

    def visit(t):
        for line in MSG[t].splitlines():
            ftype = re.sub(r"\[.*\]$", "", line.split()[0])
            if ftype in _PRIMITIVES:
                continue
            p, _, name = ftype.rpartition("/")
            full = f"{p or t.split('/')[0]}/msg/{name}"
            if full not in out:
                out.append(full)
                visit(full)

    visit(typename)
    return out


def msgdef(typename: str) -> str:
    """The complete ``ros2msg`` definition: the type's fields, then each dependency after a line of
    80 '=' and ``MSG: pkg/msg/Type`` (rosbag2's message_definition_encoding)."""
    parts = [MSG[typename]]
    for d in _deps(typename):
        parts.append("=" * 80 + f"\nMSG: {d}\n" + MSG[d])
    return "\n".join(parts) + "\n"


def _plain(obj):
    """A rosbags message as dicts and lists (what mcap_ros2's encoder takes)."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if hasattr(obj, "__dataclass_fields__"):
        return {k: _plain(getattr(obj, k)) for k in obj.__dataclass_fields__ if k != "__msgtype__"}
    return obj


def write_mcap(path: Path, messages) -> Path:
    """``messages``: (topic, msgtype, log time ns, rosbags message), in time order."""
    from mcap_ros2.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f)
        schemas = {}
        for topic, typ, t, msg in messages:
            if typ not in schemas:
                schemas[typ] = w.register_msgdef(typ, msgdef(typ))
            w.write_message(topic, schemas[typ], _plain(msg), log_time=t, publish_time=t)
        w.finish()
    return path


def rclpy_serializer() -> bool:
    """Whether :func:`write_db3` serializes with rclpy (the ROS 2 wheels are installed)."""
    return importlib.util.find_spec("rclpy") is not None


def _to_rclpy(obj, cls):
    m = cls()
    for name, ftype in cls.get_fields_and_field_types().items():
        v = getattr(obj, name)
        cur = getattr(m, name)
        if hasattr(type(cur), "get_fields_and_field_types"):
            setattr(m, name, _to_rclpy(v, type(cur)))
        elif isinstance(v, np.ndarray):
            setattr(m, name, v.tolist() if ftype.startswith("sequence") else v)
        else:
            setattr(m, name, v)
    return m


def _serializer(typestore):
    if rclpy_serializer():
        from rclpy.serialization import serialize_message

        def ser(msg, typ):
            pkg, _, name = typ.split("/")
            return serialize_message(_to_rclpy(msg, getattr(importlib.import_module(f"{pkg}.msg"), name)))
        return ser
    return lambda msg, typ: bytes(typestore.serialize_cdr(msg, typ))


_QOS = ("- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n"
        "    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n"
        "  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n"
        "  avoid_ros_namespace_conventions: false")


def write_db3(path: Path, messages, typestore) -> Path:
    """``messages`` as :func:`write_mcap`'s, into a rosbag2 sqlite3 file (schema version 4)."""
    ser = _serializer(typestore)
    db = sqlite3.connect(path)
    with db:
        db.executescript("""
            CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);
            CREATE TABLE metadata(id INTEGER PRIMARY KEY, metadata_version INTEGER NOT NULL, metadata TEXT NOT NULL);
            CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
                                serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL,
                                type_description_hash TEXT NOT NULL);
            CREATE TABLE message_definitions(id INTEGER PRIMARY KEY, topic_type TEXT NOT NULL, encoding TEXT NOT NULL,
                                             encoded_message_definition TEXT NOT NULL,
                                             type_description_hash TEXT NOT NULL);
            CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, timestamp INTEGER NOT NULL,
                                  data BLOB NOT NULL);
            CREATE INDEX timestamp_idx ON messages (timestamp ASC);
            INSERT INTO schema VALUES (4, 'jazzy');
        """)
        topics, types = {}, set()
        for topic, typ, t, msg in messages:
            if typ not in types:
                types.add(typ)
                db.execute("INSERT INTO message_definitions (topic_type, encoding, encoded_message_definition, "
                           "type_description_hash) VALUES (?, 'ros2msg', ?, '')", (typ, msgdef(typ)))
            if topic not in topics:
                cur = db.execute("INSERT INTO topics (name, type, serialization_format, offered_qos_profiles, "
                                 "type_description_hash) VALUES (?, ?, 'cdr', ?, '')", (topic, typ, _QOS))
                topics[topic] = cur.lastrowid
            db.execute("INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)",
                       (topics[topic], t, ser(msg, typ)))
    db.close()
    return path
