# BarrettHand BH8-280 (plugins/grippers/hands/barrett/hand.yaml): three fingers, a spread
# joint, two eigengrasps (spread, close), mounted on the Panda's flange. Any hand with a
# description file works the same way: name: eigengrasp, description: <name or path>.
name: eigengrasp
description: barrett
contact_band_m: 0.002
collision_margin_m: 0.001
close_steps: 12
bisections: 5
spread_values: [0.0, 0.36, 0.5]  # 0, 65 (GraspIt!'s origin), 90 deg: at 180 all fingers lie on one side
preshape_values: [0.0, 0.3, 0.5]
point_spacing_m: 0.005
seed_approach: palm
palm_rotations_deg: [0.0, 60.0, 120.0]
# Friction cones at the contacts (issue 10): a closing whose cones about the contacts' inward
# normals cannot balance is "no opposition" (fingertips resting on a top face). 0.5: the
# objects' default piece friction (docs/objects.md, 0.40-0.55 by material) x the simulators'
# finger_friction 1.0.
friction_mu: 0.5
