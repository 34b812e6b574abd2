# Fig 5 (a): a box straight between the robot and its goal.
name: scenarios/obstacle_between_1
size: [8.0, 6.0]
boundary: {thickness: 0.2, height: 1.0}
obstacles:
  - {type: box, center: [4.0, 3.0], size: [1.0, 1.0], height: 0.8}
start: [1.2, 3.0, 0.0]
goal: [6.8, 3.0]
