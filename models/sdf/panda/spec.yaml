name: panda
sdf: panda.sdf
hand_frame: panda_hand
notes: >-
  Franka Emika Panda hand (parallel gripper), 2 prismatic fingers 0..0.04 m each (0.08 m max
  opening), 1 independent: panda_finger_joint2 = 1.0 * panda_finger_joint1 (franka_ros mimic F2,
  menagerie equality F3). Joint origins z 0.0584 (F1/F2), masses hand 0.73 kg with F2's inertia,
  fingers 0.015 kg (F2/F3), finger collision boxes from F2 (right finger mirrored in y), hand body
  a box 0.063 x 0.204 x 0.058 m below the finger slides (our fit to F1/F2's spheres and capsules).
  Effort 100 N per finger (franka_ros F2; F1 says 20: 20 N cannot hold a mug by its rim
  against torsion in simulation; the maker quotes 70 N continuous), velocity 0.2 m/s,
  damping 0.3 N*s/m (F2); the
  follower has effort 0 (no actuator) and is driven through the coupler. Pad centre 0.1036 m from
  H along +z. No collision filter groups are needed (fingers are adjacent to the hand body, and
  the two fingers only touch at q = 0). Units m, kg.
approach_axis_H: [0, 0, 1]
palm_point_H: [0.0, 0.0, 0.058]
joints:
  - {name: panda_finger_joint1, lower: 0.0, upper: 0.04}
  - {name: panda_finger_joint2, lower: 0.0, upper: 0.04}
couplings:
  - {follower: panda_finger_joint2, leader: panda_finger_joint1, ratio: 1.0, offset: 0.0}
fingers:
  left: [panda_leftfinger]
  right: [panda_rightfinger]
contact_candidates:
  - {link: panda_leftfinger, finger: left, point_L: [0, 0, 0.04525], normal_L: [0, -1, 0]}
  - {link: panda_rightfinger, finger: right, point_L: [0, 0, 0.04525], normal_L: [0, 1, 0]}
fingertips:
  left: {link: panda_leftfinger, point_L: [0, 0, 0.04525]}
  right: {link: panda_rightfinger, point_L: [0, 0, 0.04525]}
open_pose: {panda_finger_joint1: 0.04, panda_finger_joint2: 0.04}
closed_pose: {panda_finger_joint1: 0.002, panda_finger_joint2: 0.002}
