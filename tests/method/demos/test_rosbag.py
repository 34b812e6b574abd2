"""ROS bag import: synthetic ROS 1 and ROS 2 bags.

The robot drives straight at 0.5 m/s along heading psi towards a wall; odometry at 20 Hz, scans
and commands at 10 Hz with different phases, so resampling, binning and the goal cut are checked.

Every check runs on each kind of bag (:data:`KINDS`): ROS 1 (``.bag``, rosbags' writer); ROS 2
MCAP written by mcap-ros2-support's ``mcap_ros2.writer`` and ROS 2 sqlite3 (``.db3``, rosbag2's
schema 4) written with Python's sqlite3 and rclpy's CDR serializer (rosbags' where rclpy is not
installed): writers other than the reader (``_bagwriters.py``). ROS 2 bags record Nav2-style
TwistStamped commands. Bag folders (metadata.yaml) are read in
:func:`test_ros2_bag_folder_db3_and_mcap`, written by rosbags.
"""

from __future__ import annotations

import math
import sqlite3

import numpy as np
import pytest

pytest.importorskip("rosbags")

from rosbags.typesys import Stores, get_typestore  # noqa: E402

from expertnav.method.demos import DemoError, load_demo  # noqa: E402
from expertnav.method.demos.rosbag import import_bag  # noqa: E402

from . import _bagwriters  # noqa: E402

BASE_NS = 1_700_000_000 * 10**9
PSI, X0, Y0, SPEED, WALL = 0.3, 1.0, 2.0, 0.5, 4.5  # heading rad, start m, m/s, wall distance m
RANGE_MAX = 8.0
ANGLE_MIN = -math.pi + math.radians(0.25)  # readings at -179.75 + 0.5 i deg: two per 1-deg bin
INC = math.radians(0.5)
NAN_BIN = 100  # both readings of this bin are NaN


def ms(x: float) -> int:
    return BASE_NS + int(round(x * 1e9))


def raw_ranges(s: float) -> np.ndarray:
    """The 720 raw readings (float32) with the robot s metres along its path."""
    a = ANGLE_MIN + np.arange(720) * INC
    with np.errstate(divide="ignore"):
        r = np.where(np.cos(a) > 1e-9, (WALL - s) / np.cos(a), np.inf)
    r[r > RANGE_MAX] = np.inf  # no return (REP 117)
    r[180 + 2 * NAN_BIN: 182 + 2 * NAN_BIN] = np.nan
    return r.astype(np.float32)


def expected_bins(s: float) -> np.ndarray:
    r = raw_ranges(s).astype(np.float64)
    r[np.isposinf(r)] = 10.0
    pairs = r[180:540].reshape(180, 2)  # bin k: readings 180 + 2k, 181 + 2k
    out = np.nanmin(np.where(np.isnan(pairs), np.inf, pairs), axis=1)
    out[NAN_BIN] = min(out[NAN_BIN - 1], out[NAN_BIN + 1])
    return np.minimum(out, 10.0)


def _messages(ts, ros1: bool):
    """(topic, msgtype, time_ns, message) sorted by time for a 6 s drive."""
    T = ts.types
    Time = T["builtin_interfaces/msg/Time"]

    def header(t_ns, frame):
        stamp = Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9)
        if ros1:
            return T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    V3, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    out = []
    for i in range(121):  # odometry 20 Hz, 0.00 .. 6.00 s
        t = 0.05 * i
        s = SPEED * t
        pose = T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=X0 + s * math.cos(PSI), y=Y0 + s * math.sin(PSI), z=0.0),
            orientation=Q(x=0.0, y=0.0, z=math.sin(PSI / 2), w=math.cos(PSI / 2)))
        tw = T["geometry_msgs/msg/Twist"](linear=V3(x=SPEED, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.0))
        msg = T["nav_msgs/msg/Odometry"](
            header=header(ms(t), "odom"), child_frame_id="base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=tw, covariance=np.zeros(36)))
        out.append(("/odom", "nav_msgs/msg/Odometry", ms(t), msg))
    for j in range(60):  # scans 10 Hz at 0.05 + 0.1 j
        t = 0.05 + 0.1 * j
        msg = T["sensor_msgs/msg/LaserScan"](
            header=header(ms(t), "laser"), angle_min=ANGLE_MIN, angle_max=ANGLE_MIN + 719 * INC, angle_increment=INC,
            time_increment=0.0, scan_time=0.1, range_min=0.05, range_max=RANGE_MAX,
            ranges=raw_ranges(SPEED * t), intensities=np.zeros(0, dtype=np.float32))
        out.append(("/scan", "sensor_msgs/msg/LaserScan", ms(t), msg))
    for j in range(60):  # commands 10 Hz at 0.02 + 0.1 j; w_j = 0.01 j marks which one was held
        t = 0.02 + 0.1 * j
        tw = T["geometry_msgs/msg/Twist"](linear=V3(x=SPEED, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.01 * j))
        if ros1:
            out.append(("/cmd_vel", "geometry_msgs/msg/Twist", ms(t), tw))
        else:  # ROS 2 (e.g. Nav2 on Jazzy) may publish TwistStamped
            out.append(("/cmd_vel", "geometry_msgs/msg/TwistStamped", ms(t),
                        T["geometry_msgs/msg/TwistStamped"](header=header(ms(t), "base_link"), twist=tw)))
    return sorted(out, key=lambda m: m[2])


def write_ros1(path, edit=None):
    """The 6 s drive as a ROS 1 bag; ``edit(typestore, messages)`` may change the message list first."""
    from rosbags.rosbag1 import Writer

    ts = get_typestore(Stores.ROS1_NOETIC)
    msgs = _messages(ts, ros1=True)
    msgs = sorted(edit(ts, msgs), key=lambda m: m[2]) if edit else msgs
    with Writer(path) as w:
        conns = {}
        for topic, typ, t, msg in msgs:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, typ, typestore=ts)
            w.write(conns[topic], t, ts.serialize_ros1(msg, typ))
    return path


def _ros2_messages(edit=None):
    ts = get_typestore(Stores.ROS2_HUMBLE)
    msgs = _messages(ts, ros1=False)
    return ts, (sorted(edit(ts, msgs), key=lambda m: m[2]) if edit else msgs)


#: bag kinds: (file suffix, writer). ROS 2 kinds need the MCAP writer (the dev extra).
KINDS = {
    "ros1": ".bag",
    "ros2-mcap": ".mcap",  # mcap_ros2.writer
    # sqlite3 + rclpy's CDR (rosbags' CDR serializer where rclpy is not installed)
    "ros2-db3" + ("" if _bagwriters.rclpy_serializer() else "-rosbags-cdr"): ".db3",
}


def write_bag(kind, stem, edit=None):
    """The 6 s drive as a bag of ``kind`` at ``stem`` + its suffix; ``edit(typestore, messages)``
    may change the message list first (message objects of that kind's typestore)."""
    path = stem.with_name(stem.name + KINDS[kind])
    if kind == "ros1":
        return write_ros1(path, edit)
    if kind == "ros2-mcap":
        pytest.importorskip("mcap_ros2")
        return _bagwriters.write_mcap(path, _ros2_messages(edit)[1])
    ts, msgs = _ros2_messages(edit)
    return _bagwriters.write_db3(path, msgs, ts)


@pytest.fixture(params=list(KINDS))
def kind(request):
    return request.param


def write_ros2(path, mcap=False):
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = get_typestore(Stores.ROS2_HUMBLE)
    plugin = StoragePlugin.MCAP if mcap else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as w:
        conns = {}
        for topic, typ, t, msg in _messages(ts, ros1=False):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, typ, typestore=ts)
            w.write(conns[topic], t, ts.serialize_cdr(msg, typ))
    return path


def check_demo(path, n_expected=54):
    demo = load_demo(path)  # validates
    a = demo.arrays()
    n = len(demo)
    assert n == n_expected
    assert demo.source == "rosbag" and demo.world == "real" and demo.world_seed is None and demo.layout == []
    assert demo.dt == 0.1
    np.testing.assert_allclose(np.diff(a["t"]), 0.1, atol=1e-12)
    k = np.arange(n)
    s = SPEED * (0.05 + 0.1 * k)  # tick k is at 0.05 + 0.1 k s: odometry held exactly there
    np.testing.assert_allclose(a["pose"][:, 0], X0 + s * math.cos(PSI), atol=1e-9)
    np.testing.assert_allclose(a["pose"][:, 1], Y0 + s * math.sin(PSI), atol=1e-9)
    np.testing.assert_allclose(a["pose"][:, 2], PSI, atol=1e-9)
    np.testing.assert_allclose(a["v"], SPEED)
    np.testing.assert_allclose(a["w"], 0.01 * k, atol=1e-12)  # the command sent 0.03 s before the tick
    assert demo.start == pytest.approx(tuple(a["pose"][0]))
    goal = np.array([X0 + 3.0 * math.cos(PSI), Y0 + 3.0 * math.sin(PSI)])  # last odometry position
    np.testing.assert_allclose(demo.goal, goal, atol=1e-9)
    assert a["delta"][-1] >= 0.3 and SPEED * (0.05 + 0.1 * n) > 2.7  # the next tick is within 0.3 m
    np.testing.assert_allclose(a["theta"], 0.0, atol=1e-6)
    for i in (0, 17, n - 1):
        np.testing.assert_allclose(a["scan"][i], expected_bins(s[i]), rtol=1e-6)
    ahead = (WALL - s) / math.cos(math.radians(0.25))  # the nearest readings: +-0.25 deg
    assert a["scan"][0, 0] == 10.0 and a["scan"][0, 90] == pytest.approx(ahead[0], rel=1e-6)
    np.testing.assert_allclose(a["lidar"], a["scan"].reshape(n, 20, 9).min(axis=2))
    np.testing.assert_allclose(a["l_min"], ahead, rtol=1e-6)
    return demo


def test_bag(tmp_path, kind):
    bag = write_bag(kind, tmp_path / "drive")
    out = import_bag(bag, out=tmp_path / "demos")
    assert out == tmp_path / "demos" / "drive.json"
    demo = check_demo(out)
    assert demo.meta["topics"] == {"scan": "/scan", "odom": "/odom", "cmd": "/cmd_vel"}
    final = demo.meta["final"]  # the state at the cut tick (k = 54), which the last command reached
    assert final["delta"] < 0.3
    assert final["pose"][0] == pytest.approx(X0 + SPEED * (0.05 + 5.4) * math.cos(PSI))
    np.testing.assert_allclose(final["scan"], expected_bins(SPEED * 5.45), rtol=1e-6)


def test_ros2_bag_folder_db3_and_mcap(tmp_path):
    bag = write_ros2(tmp_path / "drive2")
    check_demo(import_bag(bag, out=tmp_path / "a.json"))
    db3 = next(bag.glob("*.db3"))
    check_demo(import_bag(db3, out=tmp_path / "b.json"))
    mbag = write_ros2(tmp_path / "drive3", mcap=True)
    check_demo(import_bag(next(mbag.glob("*.mcap")), out=tmp_path / "c.json"))
    assert load_demo(tmp_path / "a.json").samples == load_demo(tmp_path / "c.json").samples


def test_goal_option_topics_and_errors(tmp_path, kind):
    bag = write_bag(kind, tmp_path / "drive")
    # a goal 1.5 m along the path: reached when s > 1.2 -> ticks k with 0.025 + 0.05 k <= 1.2 kept
    g = (X0 + 1.5 * math.cos(PSI), Y0 + 1.5 * math.sin(PSI))
    demo = load_demo(import_bag(bag, out=tmp_path / "g.json", goal=g))
    assert len(demo) == 24 and demo.goal == pytest.approx(g)
    with pytest.raises(DemoError, match=r"missing scan topic '/laser'.*'/cmd_vel'"):
        import_bag(bag, out=tmp_path / "x.json", scan_topic="/laser")
    with pytest.raises(DemoError, match="never comes within 0.3 m"):
        import_bag(bag, out=tmp_path / "x.json", goal=(100.0, 100.0))
    with pytest.raises(DemoError, match="starts within"):
        import_bag(bag, out=tmp_path / "x.json", goal=(X0, Y0))
    with pytest.raises(FileNotFoundError):
        import_bag(tmp_path / f"none{KINDS[kind]}", out=tmp_path / "x.json")
    assert not (tmp_path / "x.json").exists()


def _unreadable(tmp_path):
    """Paths that exist but are no readable bag: {name: path}."""
    bad = {"garbage.bag": b"this is not a bag" * 40, "empty.bag": b"", "garbage.db3": b"not sqlite" * 40,
           "garbage.mcap": b"not mcap" * 40, "notes.txt": b"hello", "empty.mcap": b"", "empty.db3": b""}
    for kind, suffix in KINDS.items():  # a good bag of each kind, cut in half or damaged in the middle
        good = write_bag(kind, tmp_path / f"good-{kind}").read_bytes()
        bad[f"truncated-{kind}{suffix}"] = good[: len(good) // 2]
        mid = bytearray(good)  # a damaged message in the middle: fails while reading, not on opening
        mid[len(good) // 2: len(good) // 2 + 512] = b"\xff" * 512
        bad[f"damaged-{kind}{suffix}"] = bytes(mid)
    empty = sqlite3.connect(tmp_path / "no_tables.db3")  # a sqlite database, but not rosbag2's
    empty.execute("CREATE TABLE notes(x TEXT)")
    empty.commit()
    empty.close()
    out = {}
    for name, data in bad.items():
        (tmp_path / name).write_bytes(data)
        out[name] = tmp_path / name
    out["no_tables.db3"] = tmp_path / "no_tables.db3"
    out["empty_folder"] = tmp_path / "empty_folder"
    out["empty_folder"].mkdir()
    return out


def test_unreadable_bags_are_one_clear_error(tmp_path, capsys):
    from expertnav.cli import main

    for name, path in _unreadable(tmp_path).items():
        with pytest.raises(DemoError, match="not a readable ROS 1 or ROS 2 bag") as e:
            import_bag(path, out=tmp_path / "out")
        assert str(e.value).startswith(f"{path}: ") and e.value.path == path, name
        assert main(["demos", "import-bag", str(path), "--out", str(tmp_path / "out")]) == 2, name
        err = capsys.readouterr().err
        assert err.startswith(f"expertnav: error: {path}: not a readable ROS 1 or ROS 2 bag"), err
        assert "Traceback" not in err
    assert "metadata.yaml" in err  # the empty folder: says what a ROS 2 bag folder lacks
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------ edited drives
def _cmd(f):
    """An ``edit`` applying f(t_s, twist) -> twist or None (dropped) to each command (the twist of
    a TwistStamped)."""
    def edit(ts, msgs):
        out = []
        for topic, typ, t, msg in msgs:
            if topic == "/cmd_vel":
                tw = f((t - BASE_NS) / 1e9, msg.twist if hasattr(msg, "twist") else msg)
                if tw is None:
                    continue
                if hasattr(msg, "twist"):
                    msg.twist = tw
                else:
                    msg = tw
            out.append((topic, typ, t, msg))
        return out
    return edit


def _twist(v: float, w: float, msg):
    msg.linear.x, msg.angular.z = v, w
    return msg


def test_an_existing_output_file_is_refused_unless_overwrite(tmp_path, capsys, kind):
    from expertnav.cli import main

    bag = write_bag(kind, tmp_path / "drive")
    out = import_bag(bag, out=tmp_path / "demos")
    before = out.read_bytes()
    g = (X0 + 1.5 * math.cos(PSI), Y0 + 1.5 * math.sin(PSI))
    with pytest.raises(FileExistsError, match=f"{out} already exists.*--overwrite"):
        import_bag(bag, out=tmp_path / "demos", goal=g)
    assert main(["demos", "import-bag", str(bag), "--out", str(out), "--goal", f"{g[0]},{g[1]}"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"expertnav: error: {out} already exists") and err.count("\n") == 1
    assert out.read_bytes() == before
    assert main(["demos", "import-bag", str(bag), "--out", str(out), "--goal", f"{g[0]},{g[1]}", "--overwrite"]) == 0
    assert len(load_demo(out)) == 24
    assert import_bag(bag, out=tmp_path / "demos", overwrite=True) == out and len(load_demo(out)) == 54


def test_a_topic_of_the_wrong_message_type_is_named(tmp_path, capsys, kind):
    from expertnav.cli import main

    def pose_stamped(ts, msgs):  # /odom recorded as geometry_msgs/PoseStamped
        P = ts.types["geometry_msgs/msg/PoseStamped"]
        return [(tp, "geometry_msgs/msg/PoseStamped", t, P(header=m.header, pose=m.pose.pose)) if tp == "/odom"
                else (tp, typ, t, m) for tp, typ, t, m in msgs]

    bag = write_bag(kind, tmp_path / "ps", edit=pose_stamped)
    words = rf"{bag}: odom topic '/odom' has type geometry_msgs/msg/PoseStamped, expected nav_msgs/msg/Odometry"
    with pytest.raises(DemoError, match=words):
        import_bag(bag, out=tmp_path / "out")
    assert main(["demos", "import-bag", str(bag), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"expertnav: error: {bag}: odom topic") and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()

    def vector3(ts, msgs):  # /cmd_vel recorded as a bare geometry_msgs/Vector3
        return [(tp, "geometry_msgs/msg/Vector3", t, getattr(m, "twist", m).linear) if tp == "/cmd_vel"
                else (tp, typ, t, m) for tp, typ, t, m in msgs]

    with pytest.raises(DemoError, match=r"cmd topic '/cmd_vel' has type geometry_msgs/msg/Vector3, expected "
                                        r"geometry_msgs/msg/Twist or geometry_msgs/msg/TwistStamped"):
        import_bag(write_bag(kind, tmp_path / "v3", edit=vector3), out=tmp_path / "out")


def test_the_last_command_is_held_past_its_last_message(tmp_path, kind):
    """teleop_twist_keyboard publishes only on key presses: a silent /cmd_vel does not end the drive."""
    bag = write_bag(kind, tmp_path / "quiet", edit=_cmd(lambda t, m: m if t < 2.0 else None))
    demo = load_demo(import_bag(bag, out=tmp_path / "quiet.json"))
    a = demo.arrays()
    assert len(demo) == 54  # to the goal, as with commands all the way
    np.testing.assert_allclose(a["w"][:20], 0.01 * np.arange(20), atol=1e-12)
    np.testing.assert_allclose(a["w"][20:], 0.19)  # the last command (1.92 s) held
    np.testing.assert_allclose(a["v"], SPEED)


def test_streams_that_share_no_time_are_one_clear_error(tmp_path, kind):
    late = _cmd(lambda t, m: m)

    def shifted(ts, msgs):  # every command 7 s late: after the last scan and odometry message
        return [(tp, typ, t + 7 * 10**9 if tp == "/cmd_vel" else t, m) for tp, typ, t, m in late(ts, msgs)]

    bag = write_bag(kind, tmp_path / "late", edit=shifted)
    with pytest.raises(DemoError, match=rf"{bag}: the topics share no time") as e:
        import_bag(bag, out=tmp_path / "late.json")
    for span in ("scan 0.05-5.95 s", "odom 0.00-6.00 s", "cmd 7.02-12.92 s"):
        assert span in str(e.value)
    assert not (tmp_path / "late.json").exists()


def test_commands_are_clipped_to_the_simulator_limits(tmp_path, kind):
    def fast(t, m):  # v 1.5 m/s throughout; w beyond +-1 rad/s for the first second
        return _twist(1.5, (-1.5 if int(t * 10) % 2 else 1.25) if t < 1.0 else 0.5, m)

    bag = write_bag(kind, tmp_path / "fast", edit=_cmd(fast))
    demo = load_demo(import_bag(bag, out=tmp_path / "fast.json"))
    a = demo.arrays()
    n = len(demo)
    assert n == 54 and np.all(a["v"] == 1.0)
    np.testing.assert_array_equal(a["w"][:10], [1.0, -1.0] * 5)
    assert np.all(a["w"][10:] == 0.5)
    assert demo.meta["clipped"] == {"v": n, "w": 10}
    assert demo.meta["raw_range"] == {"v": [1.5, 1.5], "w": [-1.5, 1.25]}
    from expertnav.method.demos.transitions import demo_transitions
    from expertnav.method.rewards import make_reward

    act = demo_transitions([demo], make_reward("expert"))["act"]  # what the expert buffer feeds the actor
    assert act.min() >= -1.0 and act.max() <= 1.0


def test_leading_idle_ticks_are_dropped(tmp_path, kind):
    """Like teleop, the trajectory starts at the first command other than (0, 0) (reverse-only is idle)."""
    def idle(t, m):  # stopped (then a reverse command, clipped to 0) for the first second
        return _twist(0.0 if t < 0.5 else -0.2, 0.0, m) if t < 1.0 else m

    bag = write_bag(kind, tmp_path / "idle", edit=_cmd(idle))
    demo = load_demo(import_bag(bag, out=tmp_path / "idle.json"))
    a = demo.arrays()
    assert len(demo) == 44 and demo.meta["idle_ticks_dropped"] == 10  # ticks 0.05 .. 0.95 s
    assert demo.meta["t0_ns"] == ms(1.05) and a["t"][0] == 0.0 and np.all(a["v"] == SPEED)
    np.testing.assert_allclose(a["pose"][0, 0], X0 + SPEED * 1.05 * math.cos(PSI), atol=1e-9)
    np.testing.assert_allclose(demo.start, a["pose"][0])
    np.testing.assert_allclose(a["w"], 0.01 * np.arange(10, 54), atol=1e-12)
    with pytest.raises(DemoError, match="every command is"):
        import_bag(write_bag(kind, tmp_path / "still", edit=_cmd(lambda t, m: _twist(0.0, 0.0, m))),
                   out=tmp_path / "still.json")
