# @package _global_
# The tuning set: what a planner change is tried on before Table I sees it. Random instances
# with object seeds 600-604 (Table I uses canonical_1, canonical_2 and random_500; the
# exemplars are canonical_0), 5 classes x {handover model, tool-use model} x 2 seeds = 100
# trials, each grasp judged for both tasks, Table I's model map. Compare a change against the
# default in the same run folder tree, e.g.:
#   taskgrasp -m +experiment=tune hydra/launcher=joblib hydra.sweep.dir=multirun/tune_default
#   taskgrasp -m +experiment=tune hydra/launcher=joblib +constraints.weights.centre_of_mass=0.25 \
#       hydra.sweep.dir=multirun/tune_com
defaults:
  - table1
  - _self_
hydra:
  sweeper:
    params:
      object: brush,cup,dustpan,screwdriver,spoon
      object.instance: random
      object.seed: range(600,605)
      seed: range(0,2)
      task: handover,tool_use
