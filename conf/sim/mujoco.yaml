# MuJoCo Franka Panda backend (taskgrasp_plugins.simulators.mujoco_panda.MujocoPandaBackend).
# Every key is a constructor keyword; units and reasons: docs/simulators-mujoco.md.
name: mujoco
timestep_s: 0.002
integrator: implicitfast
solver_iterations: 50
ls_iterations: 20
cone: elliptic
impratio: 1.0
noslip_iterations: 10
finger_friction: 1.0
torsional_friction_m: 0.005
rolling_friction_m: 0.0001
finger_condim: 4
object_condim: 4
table_friction: 0.8
arm_kp: [4500.0, 4500.0, 3500.0, 3500.0, 2000.0, 2000.0, 2000.0]
arm_kv: [450.0, 450.0, 350.0, 350.0, 200.0, 200.0, 200.0]
finger_kp_n_m: 5000.0
finger_kv_n_s_m: 100.0
grip_force_n: null
pad_timeconst_s: 0.004
pad_solimp: [0.95, 0.99, 0.001]
settle_time_s: 1.0
park_q: [0.0, -1.3, 0.0, -2.9, 0.0, 1.75, 0.785]
max_reach_m: 0.85
max_penetration_m: 0.005
ik_tolerance_m: 0.005
ik_tolerance_deg: 3.0
ik_restarts: 8
ik_damping: 0.05
path_step_m: 0.003
transit_speed_rad_s: 1.0
transit_clearance_m: 0.08
settle_tolerance_rad: 0.01
require_both_fingers: false
support_stop_force_n: 5.0  # the approach halts where the fingertips press the support this hard (0: never)
render_max_width_px: 1280
render_max_height_px: 720
znear_m: 0.01
zfar_m: 5.0
part_textures: false  # object parts get texture coordinates and a texture slot (keypoint training data)
depth_noise:
  x_res_px: 1280
  hfov_deg: 65.0
  subpixel: 0.08
  baseline_mm: 55.0
  max_incidence_deg: 80.0
  combine: sum_of_squares
  enabled: true
  variance_from: measured   # the variance fusion gets: on the noisy depth (measured) or the ideal render (ideal)
