# PyBullet Franka Panda backend (taskgrasp_plugins.simulators.pybullet_panda).
# Every key is a keyword of PybulletPandaBackend.__init__; keys shared with the MuJoCo backend
# have the same name and meaning. Units and reasons: docs/simulators-pybullet.md.
name: pybullet
timestep_s: 0.004166666666666667   # 240 Hz, the step PyBullet's solver is tuned for
solver_iterations: 150              # numSolverIterations (PyBullet default 50)
finger_friction: 1.0                # pads; Bullet multiplies it with the hull's friction
torsional_friction_m: 0.005         # pads' spinning friction, m (times the hull's friction)
table_friction: 1.0                 # table and tray (times the object's friction)
grip_force_n: null                  # per-pad grip force; null = GripperSpec.max_force_n
settle_time_s: 1.0                  # simulated time the object settles in reset
path_step_m: 0.005                  # spacing of Cartesian waypoints (descent, approach, lift)
ik_tolerance_m: 0.005               # IK and reached-pose tolerance: no IK solution within it ends
ik_tolerance_deg: 3.0               # as "unreachable", a simulated hand outside it as "tracking"
ik_restarts: 8                      # IK starts for the pre-grasp (PyBullet's answer, seed, home, park, random)
ik_damping: 0.05                    # initial damping of the limit-aware damped least squares, m
settle_tolerance_rad: 0.001         # arm settled at a path's end: every joint this close to its target
settle_timeout_s: 1.0               # longest wait for that before the reached pose is checked
support_stop_force_n: 0.0  # off: the BarrettHand brushes the tray on its approach (docs); 5.0 stops the Panda there
znear_m: 0.05                       # camera clipping planes
zfar_m: 3.0
depth_noise:                        # taskgrasp_core.sensor.DepthNoiseModel fields
  x_res_px: 1280
  hfov_deg: 65.0
  subpixel: 0.08
  baseline_mm: 55.0
  max_incidence_deg: 80.0
  combine: sum_of_squares
  enabled: true
  variance_from: measured   # the variance fusion gets: on the noisy depth (measured) or the ideal render (ideal)
park_q: [2.6, -1.2, 0.0, -2.6, 0.0, 1.6, 0.785]   # arm folded back, out of the rig's views
max_reach_m: 0.85                   # object COM farther from the base axis: UnreachableError
max_penetration_m: 0.005            # hull deeper than this in the table/tray: UnreachableError
