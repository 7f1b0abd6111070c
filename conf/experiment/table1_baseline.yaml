# @package _global_
# The baseline columns of the paper's Table I in simulation: stability criteria only (P1, P2),
# uniform seeds, 5 classes x 3 instances x 10 seeds = 150 trials. The baseline's grasp does not
# depend on the task, so each trial runs once and is judged for handover and for tool use
# (judged as pour for cups, as in the paper). Run with -m, e.g.:
#   taskgrasp -m +experiment=table1_baseline hydra/launcher=joblib
#   taskgrasp-report multirun/
defaults:
  - override /constraints: baseline
task:
  also_judge: [handover, tool_use]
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
