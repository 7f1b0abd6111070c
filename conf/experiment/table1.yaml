# @package _global_
# The task-model columns of the paper's Table I in simulation: 5 classes x {handover model,
# tool-use model} x 3 instances x 10 seeds = 300 trials, each grasp judged for both tasks (a
# cup's tool use is pour, with its pour model). Brush and dustpan tool use use the
# screwdriver's tool-use model, as in the paper (H2). Everything else is a bare taskgrasp's
# default. Run with -m, on either engine, e.g.:
#   taskgrasp -m +experiment=table1 hydra/launcher=joblib
#   taskgrasp -m +experiment=table1 hydra/launcher=joblib +sim=pybullet
#   taskgrasp-report multirun/
defaults:
  - override /constraints: task_model
task:
  also_judge: [handover, tool_use]
constraints:
  task_model:
    model_map:
      brush/tool_use: screwdriver/tool_use
      dustpan/tool_use: screwdriver/tool_use
output:
  scene_png: false
  candidates_png: false
  cloud_ply: false
# Objects no task model was fitted on: every shipped exemplar is canonical_0 (seed 0), so the
# instances are canonical_1, canonical_2 and one random draw per class (object.seed 500,
# instance random_500), each over seeds 0-9.
object:
  seed: 500
hydra:
  sweeper:
    params:
      object: brush,cup,dustpan,screwdriver,spoon
      object.instance: canonical_1,canonical_2,random
      seed: range(0,10)
      task: handover,tool_use
