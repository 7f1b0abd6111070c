# The BarrettHand BH8-280 (plugins/grippers/hands/barrett/hand.yaml): three fingers, a spread
# joint, eigengrasps spread and close. To become conf/gripper/barrett.yaml once the core
# registers hand descriptions as grippers (issue 10); the settings are panda.yaml's.
name: barrett
max_force_n: 19.6
contact_band_m: 0.002
collision_margin_m: 0.002
max_backoff_m: 0.02
pregrasp_margin_m: 0.01
max_retreat_m: 0.012
support_clearance_m: 0.004
