# Fig 5 (d): a corridor with a left turn; the goal is around the corner.
name: scenarios/corner_left
size: [8.0, 8.0]
boundary: {thickness: 0.2, height: 1.0}
obstacles:
  - {type: box, center: [3.25, 5.0], size: [6.5, 6.0], height: 1.0}
start: [1.0, 1.0, 0.0]
goal: [7.0, 7.0]
