# Fig 5 (b): a pillar and a cabinet between the robot and a goal off to the side.
name: scenarios/obstacle_between_2
size: [8.0, 6.0]
boundary: {thickness: 0.2, height: 1.0}
obstacles:
  - {type: circle, center: [3.6, 2.6], radius: 0.5, height: 1.0}
  - {type: box, center: [5.0, 3.8], size: [0.6, 1.6], yaw: 0.3, height: 0.8}
start: [1.2, 1.8, 0.4]
goal: [6.8, 4.4]
