name: allegro
sdf: allegro.sdf
hand_frame: hand_root
notes: >-
  Wonik Allegro Hand, right, 16 independent revolute joints (no coupling). Kinematics, limits,
  masses, effort 0.7 N*m, velocity 7 rad/s and damping 0.015 from RobotLocomotion/models
  allegro_hand_description (A) as restated in hand_kinematics.md section 1; fingertip capsule
  radius 0.012 from mujoco_menagerie wonik_allegro (B). Palm merged into hand_root (palm_link is
  at z 0.095 in hand_root); tip spheres merged into the distal links (tip point z 0.0267, thumb
  0.0423). Phalanges are capsules r 0.0098 along +z, the palm and base links boxes. Inertias are
  solid-box approximations of the fact-sheet collision boxes. Collision filter: palm vs the
  proximal links and thumb links 13/14, which overlap it by design; fingertips and middle
  phalanges still collide with the palm and with each other. Units m, rad, kg.
approach_axis_H: [1, 0, 0]
# Synthesis starts this hand's attempts from surface points: of 160 library + 216 pybullet attempts,
# surface starts kept 36 + 104 grasps, antipodal pairs 41 + 64, both kinds 41 + 87
# (docs/benchmarks.md, "Synthesis defaults").
synthesis_starts: surface
palm_point_H: [0.0111, 0.0, 0.06]
joints:
  - {name: joint_0, lower: -0.47, upper: 0.47}
  - {name: joint_1, lower: -0.196, upper: 1.61}
  - {name: joint_2, lower: -0.174, upper: 1.709}
  - {name: joint_3, lower: -0.227, upper: 1.618}
  - {name: joint_4, lower: -0.47, upper: 0.47}
  - {name: joint_5, lower: -0.196, upper: 1.61}
  - {name: joint_6, lower: -0.174, upper: 1.709}
  - {name: joint_7, lower: -0.227, upper: 1.618}
  - {name: joint_8, lower: -0.47, upper: 0.47}
  - {name: joint_9, lower: -0.196, upper: 1.61}
  - {name: joint_10, lower: -0.174, upper: 1.709}
  - {name: joint_11, lower: -0.227, upper: 1.618}
  - {name: joint_12, lower: 0.263, upper: 1.396}
  - {name: joint_13, lower: -0.105, upper: 1.163}
  - {name: joint_14, lower: -0.189, upper: 1.644}
  - {name: joint_15, lower: -0.162, upper: 1.719}
couplings: []
fingers:
  index: [link_0, link_1, link_2, link_3]
  middle: [link_4, link_5, link_6, link_7]
  ring: [link_8, link_9, link_10, link_11]
  thumb: [link_12, link_13, link_14, link_15]
contact_candidates:
  - {link: link_1, finger: index, point_L: [0.0098, 0, 0.027], normal_L: [1, 0, 0]}
  - {link: link_2, finger: index, point_L: [0.0098, 0, 0.0192], normal_L: [1, 0, 0]}
  - {link: link_3, finger: index, point_L: [0.012, 0, 0.0175], normal_L: [1, 0, 0]}
  - {link: link_5, finger: middle, point_L: [0.0098, 0, 0.027], normal_L: [1, 0, 0]}
  - {link: link_6, finger: middle, point_L: [0.0098, 0, 0.0192], normal_L: [1, 0, 0]}
  - {link: link_7, finger: middle, point_L: [0.012, 0, 0.0175], normal_L: [1, 0, 0]}
  - {link: link_9, finger: ring, point_L: [0.0098, 0, 0.027], normal_L: [1, 0, 0]}
  - {link: link_10, finger: ring, point_L: [0.0098, 0, 0.0192], normal_L: [1, 0, 0]}
  - {link: link_11, finger: ring, point_L: [0.012, 0, 0.0175], normal_L: [1, 0, 0]}
  - {link: link_14, finger: thumb, point_L: [0.0098, 0, 0.0257], normal_L: [1, 0, 0]}
  - {link: link_15, finger: thumb, point_L: [0.012, 0, 0.0423], normal_L: [1, 0, 0]}
  - {link: hand_root, finger: palm, point_L: [0.0111, 0, 0.06], normal_L: [1, 0, 0]}
fingertips:
  index: {link: link_3, point_L: [0, 0, 0.0267]}
  middle: {link: link_7, point_L: [0, 0, 0.0267]}
  ring: {link: link_11, point_L: [0, 0, 0.0267]}
  thumb: {link: link_15, point_L: [0, 0, 0.0423]}
open_pose: {joint_0: 0.0, joint_1: 0.0, joint_2: 0.0, joint_3: 0.0, joint_4: 0.0, joint_5: 0.0, joint_6: 0.0, joint_7: 0.0,
            joint_8: 0.0, joint_9: 0.0, joint_10: 0.0, joint_11: 0.0, joint_12: 0.5, joint_13: 0.2, joint_14: 0.0, joint_15: 0.0}
closed_pose: {joint_0: 0.0, joint_1: 0.7, joint_2: 0.6, joint_3: 0.4, joint_4: 0.0, joint_5: 0.7, joint_6: 0.6, joint_7: 0.4,
              joint_8: 0.0, joint_9: 0.7, joint_10: 0.6, joint_11: 0.4, joint_12: 1.3, joint_13: 0.6, joint_14: 0.5, joint_15: 0.5}
