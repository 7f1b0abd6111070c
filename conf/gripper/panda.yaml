# Franka Hand parallel jaw (pybullet_data's panda.urdf geometry).
name: panda
max_force_n: 70.0
contact_band_m: 0.002
collision_margin_m: 0.002
max_backoff_m: 0.02
