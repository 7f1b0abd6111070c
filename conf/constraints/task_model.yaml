# The paper's method: P1 + P2 + P3 (eq. 2; weights normalised to sum 1), seeds drawn with
# probability T_i from the task model of the trial's class and task (Section III-D).
# constraints.model=screwdriver/tool_use scores with another class's model (H2).
name: task_model
weights:
  contact_angle: 0.25
  surface_quality: 0.25
  task: 0.5
seeds: task  # task: seed weights T_i; uniform: the baseline's
model: null  # null: <class>/<task> of the trial; or <class>/<task>; or a model file path
task_model:
  name: spherical_gmm
  models_dir: null
  normalise: true
criteria:
  contact_angle:
    cone_angle_deg: 70.0
  surface_quality:
    c_max_m2: null
