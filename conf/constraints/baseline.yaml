# The paper's baseline: stability criteria only (P1 contact angle, P2 surface quality), no P3.
name: baseline
weights:
  contact_angle: 0.5
  surface_quality: 0.5
criteria:
  contact_angle:
    cone_angle_deg: 70.0
  surface_quality:
    c_max_m2: null  # the cloud's largest c (the paper's reading); a number fixes the limit in m^2
