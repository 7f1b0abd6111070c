# BarrettHand BH8-280 as a taskgrasp hand description (format: docs/hands.md).
# Every number's source is in docs/hands.md ("BarrettHand BH8-280: the numbers").
format: taskgrasp-hand
version: 1
name: barrett
urdf: barrett.urdf            # relative to this file; mesh paths in it are relative to the URDF
root_link: bh_base_link       # the palm, bolted to the arm's flange
mount:                        # pose of root_link in the Panda flange frame (panda_link8)
  xyz: [0.0, 0.0, 0.0]        #   the palm's base face on the flange (no adapter plate modelled)
  rpy: [0.0, 0.0, -0.785398]  #   the Franka Hand's -45 deg, so the TCP axes match the Panda's
tcp:                          # in root_link: z = approach, y = closing axis (F3 closes along +y,
  xyz: [0.0, 0.0, 0.12]       #   F1 and F2 along -y at spread 0); 41 mm in front of the palm face
  rpy: [0.0, 0.0, 0.0]        #   (z = 0.079 m)
joints:                       # the hand's DoF vector q, in this order
  - {name: bh_j11_joint, actuated: true}                                  # spread, F1
  - {name: bh_j21_joint, actuated: false, mimic: {joint: bh_j11_joint, multiplier: 1.0, offset: 0.0}}
  - {name: bh_j12_joint, actuated: true}                                  # F1 proximal
  - {name: bh_j13_joint, actuated: false, mimic: {joint: bh_j12_joint, multiplier: 0.333333333, offset: 0.0}}
  - {name: bh_j22_joint, actuated: true}                                  # F2 proximal
  - {name: bh_j23_joint, actuated: false, mimic: {joint: bh_j22_joint, multiplier: 0.333333333, offset: 0.0}}
  - {name: bh_j32_joint, actuated: true}                                  # F3 proximal
  - {name: bh_j33_joint, actuated: false, mimic: {joint: bh_j32_joint, multiplier: 0.333333333, offset: 0.0}}
actuators:                    # position servos: kp (N m/rad), kv (N m s/rad), force_limit (N m)
  bh_j11_joint: {kp: 50.0, kv: 1.0, force_limit: 2.3}
  bh_j12_joint: {kp: 50.0, kv: 0.5, force_limit: 2.3}
  bh_j22_joint: {kp: 50.0, kv: 0.5, force_limit: 2.3}
  bh_j32_joint: {kp: 50.0, kv: 0.5, force_limit: 2.3}
eigengrasps:                  # GraspIt!'s Barrett eigengrasps (models/robots/Barrett/eigen)
  names: [spread, close]
  origin: [1.13, 1.13, 0.79, 0.263333333, 0.79, 0.263333333, 0.79, 0.263333333]
  basis:                      # q = origin + basis.T @ a; a is the driving joint's angle (rad)
    - [1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    - [0.0, 0.0, 1.0, 0.333333333, 1.0, 0.333333333, 1.0, 0.333333333]
  amplitude_range: [[-1.13, 2.01159265], [-0.79, 1.65346095]]
  close: close
fingers:
  - name: f1
    joints: [bh_j11_joint, bh_j12_joint, bh_j13_joint]
    links: [bh_finger_11_link, bh_finger_12_link, bh_finger_13_link]
    contact_links: [bh_finger_12_link, bh_finger_13_link]
  - name: f2
    joints: [bh_j21_joint, bh_j22_joint, bh_j23_joint]
    links: [bh_finger_21_link, bh_finger_22_link, bh_finger_23_link]
    contact_links: [bh_finger_22_link, bh_finger_23_link]
  - name: f3
    joints: [bh_j32_joint, bh_j33_joint]
    links: [bh_finger_32_link, bh_finger_33_link]
    contact_links: [bh_finger_32_link, bh_finger_33_link]
palm_links: [bh_base_link]
max_force_n: 19.6             # data sheet: 2.0 kg active fingertip force per finger
source: "BH8-280 URDF and meshes from pybullet-grasper 0.0.2 (L. Rustler, CC BY 4.0), cleaned as ATTRIBUTION.md says; couplings and eigengrasps from GraspIt!; masses from Barrett"
