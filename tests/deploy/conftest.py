import os
import sys

# tests/deploy/simrobot.py (the simulator as a robot on ROS 1 and ROS 2) is shared by ros/ and ros2/
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
