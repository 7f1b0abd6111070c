# Franka Hand parallel jaw (pybullet_data's panda.urdf geometry).
name: panda
max_force_n: 70.0
contact_band_m: 0.002
collision_margin_m: 0.002
max_backoff_m: 0.02
pregrasp_margin_m: 0.01
# Fingertips may rest on the support (force-controlled descent, docs/objects.md "Hard shapes"):
# the retreat aims at the support plane itself and may go 20 mm back along the approach.
max_retreat_m: 0.02
support_clearance_m: 0.0
max_level_deg: 60.0  # ours: level the hand over a flat object (0 = the paper's closing)
contact_inset_m: 0.002  # ours: a pad must touch 2 mm inside its edges (null = old footprint)
pad_length_m: 0.0174  # ours: only the flat 17.4 mm pad at each fingertip grips (null = the whole inner face)
below_support_tol_m: 0.001  # cloud points more than 1 mm below the support are fusion artefacts
