name: jaco
sdf: jaco.sdf
hand_frame: hand_base
notes: >-
  Kinova Jaco KG-3 three-finger hand; hand_base is the link_6 frame, fingers point along -z.
  6 revolute joints (proximal + distal per finger, as in kinova-ros K2), 3 independent: each
  joint_finger_tip_k = 1.0 * joint_finger_k. Ratio choice: the only public coupling is robosuite's
  soft tendon 0.4*q_prox - 0.4*q_dist (K3), i.e. equal angles; no official mimic ratio exists and
  the real distal is underactuated (wraps after proximal contact), so 1.0 is an approximation.
  Finger mounts from RobotLocomotion/models jaco_description (K1), limits proximal 0..1.51,
  distal 0..2 (K2; with ratio 1 the distal only uses 0..1.51), effort 2 N*m and velocity 1 rad/s
  (K2), damping 0.01 (our choice), masses hand 0.727 / finger links 0.01 kg (K2). Palm is a
  cylinder r 0.042 from z 0 to -0.11 (K1 sphere model), phalanges are capsules fitted to K1's
  collision spheres (pad side = +y of the finger frames). Collision filter: palm vs proximal
  links (their bases sit inside the palm shell). Units m, rad, kg.
approach_axis_H: [0, 0, -1]
# Synthesis starts this hand's attempts from surface points: of 160 library + 216 pybullet attempts,
# surface starts kept 53 + 124 grasps, antipodal pairs 34 + 102, both kinds 48 on the library
# (docs/benchmarks.md, "Synthesis defaults").
synthesis_starts: surface
palm_point_H: [0.0, 0.0, -0.11]
joints:
  - {name: joint_finger_1, lower: 0.0, upper: 1.51}
  - {name: joint_finger_tip_1, lower: 0.0, upper: 2.0}
  - {name: joint_finger_2, lower: 0.0, upper: 1.51}
  - {name: joint_finger_tip_2, lower: 0.0, upper: 2.0}
  - {name: joint_finger_3, lower: 0.0, upper: 1.51}
  - {name: joint_finger_tip_3, lower: 0.0, upper: 2.0}
couplings:
  - {follower: joint_finger_tip_1, leader: joint_finger_1, ratio: 1.0, offset: 0.0}
  - {follower: joint_finger_tip_2, leader: joint_finger_2, ratio: 1.0, offset: 0.0}
  - {follower: joint_finger_tip_3, leader: joint_finger_3, ratio: 1.0, offset: 0.0}
fingers:
  finger_1: [link_finger_1, link_finger_tip_1]
  finger_2: [link_finger_2, link_finger_tip_2]
  finger_3: [link_finger_3, link_finger_tip_3]
contact_candidates:
  - {link: link_finger_1, finger: finger_1, point_L: [0.024, 0.004, 0], normal_L: [0, 1, 0]}
  - {link: link_finger_tip_1, finger: finger_1, point_L: [0.025, 0.005, 0], normal_L: [0, 1, 0]}
  - {link: link_finger_2, finger: finger_2, point_L: [0.024, 0.004, 0], normal_L: [0, 1, 0]}
  - {link: link_finger_tip_2, finger: finger_2, point_L: [0.025, 0.005, 0], normal_L: [0, 1, 0]}
  - {link: link_finger_3, finger: finger_3, point_L: [0.024, 0.004, 0], normal_L: [0, 1, 0]}
  - {link: link_finger_tip_3, finger: finger_3, point_L: [0.025, 0.005, 0], normal_L: [0, 1, 0]}
  - {link: hand_base, finger: palm, point_L: [0.0, 0.0, -0.11], normal_L: [0, 0, -1]}
fingertips:
  finger_1: {link: link_finger_tip_1, point_L: [0.035, -0.005, 0]}
  finger_2: {link: link_finger_tip_2, point_L: [0.035, -0.005, 0]}
  finger_3: {link: link_finger_tip_3, point_L: [0.035, -0.005, 0]}
open_pose: {joint_finger_1: 0.0, joint_finger_tip_1: 0.0, joint_finger_2: 0.0, joint_finger_tip_2: 0.0, joint_finger_3: 0.0, joint_finger_tip_3: 0.0}
closed_pose: {joint_finger_1: 0.8, joint_finger_tip_1: 0.8, joint_finger_2: 0.8, joint_finger_tip_2: 0.8, joint_finger_3: 0.8, joint_finger_tip_3: 0.8}
