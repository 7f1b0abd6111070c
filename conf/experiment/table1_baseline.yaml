# @package _global_
# The baseline columns of the paper's Table I in simulation: stability criteria only (P1, P2),
# 5 classes x 3 instances x 10 seeds = 30 trials per class, each judged for handover and for
# tool use (judged as pour for cups, as in the paper). Run with -m, e.g.:
#   taskgrasp -m +experiment=table1_baseline hydra/launcher=joblib
#   taskgrasp-report --by object,task multirun/
output:
  scene_png: false
  cloud_ply: false
hydra:
  sweeper:
    params:
      object: brush,cup,dustpan,screwdriver,spoon
      object.instance: canonical_0,canonical_1,canonical_2
      seed: range(0,10)
      task: handover,tool_use
