# The paper's baseline: stability criteria only (P1 contact angle, P2 surface quality). P3 is
# still evaluated with the task model of the trial's class and task (weight 0) and reported, so
# every result carries it; seeds are drawn uniformly.
name: baseline
weights:
  contact_angle: 0.5
  surface_quality: 0.5
  task: 0.0
seeds: uniform
model: null
task_model:
  name: spherical_gmm
  models_dir: null  # the shipped models; or a folder of <class>__<task>.json files
  normalise: true
criteria:
  contact_angle:
    cone_angle_deg: 70.0
  surface_quality:
    c_max_m2: null  # the cloud's largest c (the paper's reading); a number fixes the limit in m^2
