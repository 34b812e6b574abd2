# Stand-in for the paper's Fig 3b: an indoor cleaning site (a hall of two rooms joined by a
# doorway, a corridor along one side with two doorways into the hall, pillars and furniture).
name: expert_hall
description: 20 m x 12 m hall with a corridor, doorways, pillars and furniture-sized boxes
size: [20.0, 12.0]
boundary: {thickness: 0.2, height: 2.5}
obstacles:
  # corridor wall (y = 4) with doorways at x in [4.0, 5.4] and [13.0, 14.4]
  - {type: wall, from: [0.0, 4.0], to: [4.0, 4.0], thickness: 0.15, height: 2.5}
  - {type: wall, from: [5.4, 4.0], to: [13.0, 4.0], thickness: 0.15, height: 2.5}
  - {type: wall, from: [14.4, 4.0], to: [20.0, 4.0], thickness: 0.15, height: 2.5}
  # wall between the two rooms (x = 10) with a doorway at y in [7.4, 9.0]
  - {type: wall, from: [10.0, 4.0], to: [10.0, 7.4], thickness: 0.15, height: 2.5}
  - {type: wall, from: [10.0, 9.0], to: [10.0, 12.0], thickness: 0.15, height: 2.5}
  # pillars
  - {type: circle, center: [3.0, 8.0], radius: 0.25, height: 2.5}
  - {type: circle, center: [7.0, 8.0], radius: 0.25, height: 2.5}
  - {type: circle, center: [13.5, 7.0], radius: 0.25, height: 2.5}
  - {type: circle, center: [17.0, 7.0], radius: 0.25, height: 2.5}
  - {type: circle, center: [15.5, 10.2], radius: 0.25, height: 2.5}
  # furniture
  - {type: box, center: [1.8, 10.8], size: [1.6, 0.8], height: 0.8}
  - {type: box, center: [7.5, 5.3], size: [1.2, 0.6], height: 0.9}
  - {type: box, center: [6.0, 10.9], size: [1.0, 1.0], yaw: 0.2, height: 0.8}
  - {type: box, center: [15.6, 5.0], size: [2.0, 0.7], height: 0.9}
  - {type: box, center: [18.6, 9.2], size: [0.8, 1.6], height: 1.2}
  - {type: box, center: [12.2, 11.0], size: [1.4, 0.7], yaw: -0.1, height: 0.75}
  # corridor furniture: a bench and a cabinet
  - {type: box, center: [8.0, 0.55], size: [1.5, 0.5], height: 0.5}
  - {type: box, center: [17.0, 3.55], size: [1.2, 0.5], height: 1.8}
spawn:
  regions: [[0.5, 0.5, 19.5, 11.5]]
  clearance: 0.6
  goal_distance: [1.5, 3.5]
