# The paper's Fig 3c: a walled training area filled with various shapes, plus 4 cubes that
# move to new random free places at every episode reset (section 5.3).
name: training_arena
description: 12 m x 12 m walled arena with boxes, cylinders, L-shapes and triangles; 4 moving cubes
size: [12.0, 12.0]
boundary: {thickness: 0.2, height: 1.0}
obstacles:
  - {type: box, center: [3.0, 3.0], size: [1.2, 0.8], yaw: 0.3, height: 0.8}
  - {type: circle, center: [6.2, 2.4], radius: 0.4, height: 1.0}
  - {type: polygon, height: 0.8, points: [[8.2, 2.0], [10.0, 2.0], [10.0, 2.6], [8.8, 2.6], [8.8, 4.2], [8.2, 4.2]]}
  - {type: polygon, height: 0.6, points: [[2.2, 6.3], [3.8, 6.5], [2.8, 7.8]]}
  - {type: circle, center: [6.0, 6.2], radius: 0.5, height: 1.2}
  - {type: box, center: [9.3, 7.0], size: [0.8, 1.6], yaw: -0.4, height: 0.8}
  - {type: polygon, height: 0.8, points: [[4.5, 9.0], [6.8, 9.0], [6.8, 9.6], [5.1, 9.6], [5.1, 10.8], [4.5, 10.8]]}
  - {type: circle, center: [2.4, 10.0], radius: 0.35, height: 1.0}
  - {type: box, center: [9.5, 10.2], size: [1.0, 1.0], yaw: 0.7, height: 0.6}
  - {type: polygon, height: 0.6, points: [[7.0, 4.5], [8.2, 4.6], [7.6, 5.5]]}
  - {type: wall, from: [0.1, 4.8], to: [1.6, 4.8], thickness: 0.15, height: 1.0}
movers:
  - {type: box, size: [0.5, 0.5], height: 0.5, count: 4}
spawn:
  regions: [[0.5, 0.5, 11.5, 11.5]]
  clearance: 0.6
  goal_distance: [1.5, 6.0]
