#!/usr/bin/env bash
# Install ROS 1 (Debian's own packages) for the ROS 1 bridge tests (tests/deploy/ros/test_ros_node.py).
# Idempotent: does nothing when the packages are already installed. Debian bookworm provides
#   python3-rospy        rospy (client library)        python3-rosmaster  rosmaster (the master)
#   python3-sensor-msgs  sensor_msgs/LaserScan         python3-nav-msgs   nav_msgs/Odometry
#   python3-geometry-msgs geometry_msgs/Twist, PoseStamped  python3-std-msgs  std_msgs/Bool, String
# (the full `ros-core` metapackage, with roscore/roslaunch, also works but is ~80 packages).
# They install for the system Python (/usr/lib/python3/dist-packages); expertnav.deploy.ros.import_rospy
# appends that folder to the venv's sys.path (after the venv's own packages).
# Without apt-get (not Debian) it only warns: the ROS end-to-end test then skips itself.
set -euo pipefail

PKGS=(python3-rospy python3-rosmaster python3-sensor-msgs python3-nav-msgs python3-geometry-msgs python3-std-msgs)

missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "ros_setup: ROS 1 packages already installed"
  exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "ros_setup: warning: no apt-get; not installing ${missing[*]} (the ROS test will skip)" >&2
  exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO="sudo -n"; else
    echo "ros_setup: error: need root (or sudo) to install ${missing[*]}" >&2
    exit 1
  fi
fi
echo "ros_setup: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
log=$(mktemp)
trap 'rm -f "$log"' EXIT
{ $SUDO apt-get update -qq && $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"; } >"$log" 2>&1 \
  || { cat "$log" >&2; echo "ros_setup: error: apt-get failed" >&2; exit 1; }
/usr/bin/python3 -c "import rospy, sensor_msgs.msg, nav_msgs.msg, geometry_msgs.msg, std_msgs.msg" \
  || { echo "ros_setup: error: rospy still not importable by /usr/bin/python3" >&2; exit 1; }
echo "ros_setup: done"
