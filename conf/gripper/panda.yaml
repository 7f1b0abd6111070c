# Franka Hand parallel jaw (pybullet_data's panda.urdf geometry).
name: panda
max_force_n: 70.0
contact_band_m: 0.002
collision_margin_m: 0.002
max_backoff_m: 0.02
pregrasp_margin_m: 0.01
max_retreat_m: 0.012
support_clearance_m: 0.004
