name: shadow
sdf: shadow.sdf
hand_frame: rh_palm
notes: >-
  Shadow Dexterous Hand E, right (rh_ prefix), 22 finger joints without the wrist (the wrist is the
  free floating base), 18 independent: J1 (DIP) = 1.0 * J2 (PIP) on FF/MF/RF/LF via drake:mimic (the
  common simplification of the underactuated J0 tendon; gym's soft tendon suggests 1.142, hardware
  is underactuated). Kinematics and limits from mujoco_menagerie shadow_hand (S1), distal tip z 0.026
  from sr_common (S2), capsule radii/lengths from gym/DexGraspNet (S3), masses S1, palm box S3; all as
  restated in hand_kinematics.md section 2. Effort 1 N*m per finger joint, THJ5 3 N*m, THJ4 2 N*m
  (S1 actuator force ranges); the coupled J1 joints have effort 0 so Drake adds no actuator.
  Damping 0.05 (S1), velocity 2 rad/s (our choice). Inertias are solid-box approximations.
  Collision filter: palm + LF metacarpal vs all proximal links and the LF knuckle (they overlap by
  design); and thproximal vs thmiddle (they overlap across the zero-length thhub); middle and distal phalanges collide with the palm and each other. Units m, rad, kg.
approach_axis_H: [0, -1, 0]
# Synthesis starts this hand's attempts from antipodal pairs: of 160 library + 216 pybullet attempts,
# antipodal pairs kept 61 + 89 grasps, surface starts 39 + 94 at about twice the CPU, both kinds 54
# on the library (docs/benchmarks.md, "Synthesis defaults").
synthesis_starts: antipodal
palm_point_H: [0.011, -0.0111, 0.055]
joints:
  - {name: rh_FFJ4, lower: -0.349066, upper: 0.349066}
  - {name: rh_FFJ3, lower: -0.261799, upper: 1.5708}
  - {name: rh_FFJ2, lower: 0.0, upper: 1.5708}
  - {name: rh_FFJ1, lower: 0.0, upper: 1.5708}
  - {name: rh_MFJ4, lower: -0.349066, upper: 0.349066}
  - {name: rh_MFJ3, lower: -0.261799, upper: 1.5708}
  - {name: rh_MFJ2, lower: 0.0, upper: 1.5708}
  - {name: rh_MFJ1, lower: 0.0, upper: 1.5708}
  - {name: rh_RFJ4, lower: -0.349066, upper: 0.349066}
  - {name: rh_RFJ3, lower: -0.261799, upper: 1.5708}
  - {name: rh_RFJ2, lower: 0.0, upper: 1.5708}
  - {name: rh_RFJ1, lower: 0.0, upper: 1.5708}
  - {name: rh_LFJ5, lower: 0.0, upper: 0.785398}
  - {name: rh_LFJ4, lower: -0.349066, upper: 0.349066}
  - {name: rh_LFJ3, lower: -0.261799, upper: 1.5708}
  - {name: rh_LFJ2, lower: 0.0, upper: 1.5708}
  - {name: rh_LFJ1, lower: 0.0, upper: 1.5708}
  - {name: rh_THJ5, lower: -1.0472, upper: 1.0472}
  - {name: rh_THJ4, lower: 0.0, upper: 1.22173}
  - {name: rh_THJ3, lower: -0.20944, upper: 0.20944}
  - {name: rh_THJ2, lower: -0.698132, upper: 0.698132}
  - {name: rh_THJ1, lower: -0.261799, upper: 1.5708}
couplings:
  - {follower: rh_FFJ1, leader: rh_FFJ2, ratio: 1.0, offset: 0.0}
  - {follower: rh_MFJ1, leader: rh_MFJ2, ratio: 1.0, offset: 0.0}
  - {follower: rh_RFJ1, leader: rh_RFJ2, ratio: 1.0, offset: 0.0}
  - {follower: rh_LFJ1, leader: rh_LFJ2, ratio: 1.0, offset: 0.0}
fingers:
  index: [rh_ffknuckle, rh_ffproximal, rh_ffmiddle, rh_ffdistal]
  middle: [rh_mfknuckle, rh_mfproximal, rh_mfmiddle, rh_mfdistal]
  ring: [rh_rfknuckle, rh_rfproximal, rh_rfmiddle, rh_rfdistal]
  little: [rh_lfmetacarpal, rh_lfknuckle, rh_lfproximal, rh_lfmiddle, rh_lfdistal]
  thumb: [rh_thbase, rh_thproximal, rh_thhub, rh_thmiddle, rh_thdistal]
contact_candidates:
  - {link: rh_ffproximal, finger: index, point_L: [0, -0.010, 0.0225], normal_L: [0, -1, 0]}
  - {link: rh_ffmiddle, finger: index, point_L: [0, -0.00805, 0.0125], normal_L: [0, -1, 0]}
  - {link: rh_ffdistal, finger: index, point_L: [0, -0.00705, 0.016], normal_L: [0, -1, 0]}
  - {link: rh_mfproximal, finger: middle, point_L: [0, -0.010, 0.0225], normal_L: [0, -1, 0]}
  - {link: rh_mfmiddle, finger: middle, point_L: [0, -0.00805, 0.0125], normal_L: [0, -1, 0]}
  - {link: rh_mfdistal, finger: middle, point_L: [0, -0.00705, 0.016], normal_L: [0, -1, 0]}
  - {link: rh_rfproximal, finger: ring, point_L: [0, -0.010, 0.0225], normal_L: [0, -1, 0]}
  - {link: rh_rfmiddle, finger: ring, point_L: [0, -0.00805, 0.0125], normal_L: [0, -1, 0]}
  - {link: rh_rfdistal, finger: ring, point_L: [0, -0.00705, 0.016], normal_L: [0, -1, 0]}
  - {link: rh_lfproximal, finger: little, point_L: [0, -0.010, 0.0225], normal_L: [0, -1, 0]}
  - {link: rh_lfmiddle, finger: little, point_L: [0, -0.00805, 0.0125], normal_L: [0, -1, 0]}
  - {link: rh_lfdistal, finger: little, point_L: [0, -0.00705, 0.016], normal_L: [0, -1, 0]}
  - {link: rh_thproximal, finger: thumb, point_L: [0, -0.013, 0.019], normal_L: [0, -1, 0]}
  - {link: rh_thmiddle, finger: thumb, point_L: [-0.011, 0, 0.016], normal_L: [-1, 0, 0]}
  - {link: rh_thdistal, finger: thumb, point_L: [0, -0.00918, 0.016], normal_L: [0, -1, 0]}
  - {link: rh_palm, finger: palm, point_L: [0.011, -0.0111, 0.055], normal_L: [0, -1, 0]}
fingertips:
  index: {link: rh_ffdistal, point_L: [0, 0, 0.026]}
  middle: {link: rh_mfdistal, point_L: [0, 0, 0.026]}
  ring: {link: rh_rfdistal, point_L: [0, 0, 0.026]}
  little: {link: rh_lfdistal, point_L: [0, 0, 0.026]}
  thumb: {link: rh_thdistal, point_L: [0, 0, 0.0275]}
open_pose: {rh_FFJ4: 0.0, rh_FFJ3: 0.0, rh_FFJ2: 0.0, rh_FFJ1: 0.0, rh_MFJ4: 0.0, rh_MFJ3: 0.0, rh_MFJ2: 0.0, rh_MFJ1: 0.0,
            rh_RFJ4: 0.0, rh_RFJ3: 0.0, rh_RFJ2: 0.0, rh_RFJ1: 0.0, rh_LFJ5: 0.0, rh_LFJ4: 0.0, rh_LFJ3: 0.0, rh_LFJ2: 0.0,
            rh_LFJ1: 0.0, rh_THJ5: 0.0, rh_THJ4: 0.0, rh_THJ3: 0.0, rh_THJ2: 0.0, rh_THJ1: 0.0}
closed_pose: {rh_FFJ4: 0.0, rh_FFJ3: 0.8, rh_FFJ2: 0.6, rh_FFJ1: 0.6, rh_MFJ4: 0.0, rh_MFJ3: 0.8, rh_MFJ2: 0.6, rh_MFJ1: 0.6,
              rh_RFJ4: 0.0, rh_RFJ3: 0.8, rh_RFJ2: 0.6, rh_RFJ1: 0.6, rh_LFJ5: 0.1, rh_LFJ4: 0.0, rh_LFJ3: 0.8, rh_LFJ2: 0.6,
              rh_LFJ1: 0.6, rh_THJ5: 0.8, rh_THJ4: 1.2, rh_THJ3: 0.0, rh_THJ2: -0.2, rh_THJ1: 0.2}
