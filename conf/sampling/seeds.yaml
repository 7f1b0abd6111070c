# Paper, Section III-D: 45 seeds x 3 rotations, 3 refinement iterations (15 deg, 5 mm, halved).
name: seeds
# Candidate filters, each with its settings: add one with +sampling.filters.NAME={}, drop one
# with ~sampling.filters.NAME (a plain list of names works too).
filters:
  table_clearance:
    clearance_m: 0.003  # the palm
    fingertip_clearance_m: -0.001  # fingertips may touch the support (force-controlled descent)
n_seeds: 45
rotations_deg: [0.0, 20.0, -20.0]
refine_iterations: 3
refine_angle_deg: 15.0
refine_offset_m: 0.005
seed_with_replacement: false
finger_clearance_m: 0.004
min_accepted: 5  # ours: fewer accepted candidates than this draw another round of seeds
max_rounds: 3
