# The Franka Hand as a taskgrasp hand description (format: docs/hands.md). Its URDF is
# pybullet_data's franka_panda/panda.urdf, read in place; the hand is the subtree under
# root_link (panda_hand, panda_leftfinger, panda_rightfinger). Numbers as in
# plugins/grippers/panda_spec.py.
format: taskgrasp-hand
version: 1
name: panda
urdf_package: pybullet_data   # urdf is relative to this installed package's folder
urdf: franka_panda/panda.urdf
root_link: panda_hand
mount:                        # panda_hand_joint in panda.urdf
  xyz: [0.0, 0.0, 0.0]
  rpy: [0.0, 0.0, -0.785398163397]
tcp:                          # Franka's TCP: 0.1034 m in front of the flange, between the pads
  xyz: [0.0, 0.0, 0.1034]
  rpy: [0.0, 0.0, 0.0]
joints:
  - {name: panda_finger_joint1, actuated: true}
  - {name: panda_finger_joint2, actuated: false, mimic: {joint: panda_finger_joint1, multiplier: 1.0, offset: 0.0}}
actuators:                    # kp (N/m), kv (N s/m), force_limit (N): the MuJoCo backend's
  panda_finger_joint1: {kp: 5000.0, kv: 100.0, force_limit: 70.0}   # finger servo, Franka's 70 N
eigengrasps:
  names: [close]
  origin: [0.04, 0.04]        # fully open: 0.08 m between the pads
  basis: [[-1.0, -1.0]]       # panda_spec's [1, 1], signed so that a positive amplitude closes
  amplitude_range: [[0.0, 0.04]]
  close: close
fingers:
  - name: left
    joints: [panda_finger_joint1]
    links: [panda_leftfinger]
    contact_links: [panda_leftfinger]
  - name: right
    joints: [panda_finger_joint2]
    links: [panda_rightfinger]
    contact_links: [panda_rightfinger]
palm_links: [panda_hand]
max_force_n: 70.0             # Franka Hand: 70 N continuous grasping force
source: "pybullet_data franka_panda/panda.urdf (Franka Emika Panda, as shipped with PyBullet), read in place"
