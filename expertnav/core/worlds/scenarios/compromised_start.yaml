# Fig 5 (c): a compromised start, close to and facing a wall, with the goal behind the robot.
name: scenarios/compromised_start
size: [8.0, 6.0]
boundary: {thickness: 0.2, height: 1.0}
obstacles:
  - {type: box, center: [4.5, 1.4], size: [1.0, 0.6], height: 0.8}
start: [0.6, 3.0, 3.1416]
goal: [6.5, 3.0]
