name: barrett
sdf: barrett.sdf
hand_frame: bh_base_link
notes: >-
  Barrett BH8-282, 8 revolute joints, 4 independent: bh_j21 = 1.0 * bh_j11 (synchronous spread) and
  bh_jk3 = 0.344262 * bh_jk2 (= 0.84/2.44, the ROS mimic ratio of RobotnikAutomation
  barrett_hand_common, R) for k = 1, 2, 3. Kinematics and limits from R; masses (palm 0.50573, spread
  0.14109, proximal 0.062139, distal 0.041377 kg) and the primitive collision set from
  jhu-lcsr/barrett_model (J), shifted -0.0163 m in z into R's base frame; distal link 0.05 m with a
  45 deg bend toward the palm side (J); all as restated in hand_kinematics.md section 3. Effort
  5 N*m on the spread and proximal joints (our choice: about 15-20 N at the fingertip over a 0.07 m
  proximal link, well below R's 30 N*m placeholder), followers effort 0 (no actuator); velocity
  2 rad/s (R), damping 0.1 (our choice). The TorqueSwitch breakaway is not modelled (fixed ratio).
  Collision filter: palm vs the proximal links (they overlap the palm knuckles by design).
  Units m, rad, kg.
approach_axis_H: [0, 0, 1]
palm_point_H: [0.0, 0.0, 0.06213]
joints:
  - {name: bh_j11, lower: 0.0, upper: 3.1416}
  - {name: bh_j12, lower: 0.0, upper: 2.44}
  - {name: bh_j13, lower: 0.0, upper: 0.84}
  - {name: bh_j21, lower: 0.0, upper: 3.1416}
  - {name: bh_j22, lower: 0.0, upper: 2.44}
  - {name: bh_j23, lower: 0.0, upper: 0.84}
  - {name: bh_j32, lower: 0.0, upper: 2.44}
  - {name: bh_j33, lower: 0.0, upper: 0.84}
couplings:
  - {follower: bh_j21, leader: bh_j11, ratio: 1.0, offset: 0.0}
  - {follower: bh_j13, leader: bh_j12, ratio: 0.344262, offset: 0.0}
  - {follower: bh_j23, leader: bh_j22, ratio: 0.344262, offset: 0.0}
  - {follower: bh_j33, leader: bh_j32, ratio: 0.344262, offset: 0.0}
fingers:
  finger_1: [bh_finger_11_link, bh_finger_12_link, bh_finger_13_link]
  finger_2: [bh_finger_21_link, bh_finger_22_link, bh_finger_23_link]
  finger_3: [bh_finger_32_link, bh_finger_33_link]
contact_candidates:
  - {link: bh_finger_12_link, finger: finger_1, point_L: [-0.035, 0.011, 0], normal_L: [0, 1, 0]}
  - {link: bh_finger_13_link, finger: finger_1, point_L: [-0.011667, 0.023689, 0], normal_L: [0.707107, 0.707107, 0]}
  - {link: bh_finger_22_link, finger: finger_2, point_L: [-0.035, 0.011, 0], normal_L: [0, 1, 0]}
  - {link: bh_finger_23_link, finger: finger_2, point_L: [-0.011667, 0.023689, 0], normal_L: [0.707107, 0.707107, 0]}
  - {link: bh_finger_32_link, finger: finger_3, point_L: [-0.035, 0.011, 0], normal_L: [0, 1, 0]}
  - {link: bh_finger_33_link, finger: finger_3, point_L: [-0.011667, 0.023689, 0], normal_L: [0.707107, 0.707107, 0]}
  - {link: bh_base_link, finger: palm, point_L: [0.0, 0.0, 0.06213], normal_L: [0, 0, 1]}
fingertips:
  finger_1: {link: bh_finger_13_link, point_L: [-0.035355, 0.035355, 0]}
  finger_2: {link: bh_finger_23_link, point_L: [-0.035355, 0.035355, 0]}
  finger_3: {link: bh_finger_33_link, point_L: [-0.035355, 0.035355, 0]}
open_pose: {bh_j11: 0.0, bh_j12: 0.2, bh_j13: 0.0688524, bh_j21: 0.0, bh_j22: 0.2, bh_j23: 0.0688524, bh_j32: 0.2, bh_j33: 0.0688524}
closed_pose: {bh_j11: 0.0, bh_j12: 1.4, bh_j13: 0.4819668, bh_j21: 0.0, bh_j22: 1.4, bh_j23: 0.4819668, bh_j32: 1.4, bh_j33: 0.4819668}
