# @package _global_
# Grasps on shapes no generator made (issue 21): the modelled and scanned meshes of the mesh
# corpus that have a spec (tests/data/corpus/, docs/objects.md "Mesh corpus"), each with its
# own class's task models, x {handover, tool use} x seeds 0-9; every grasp judged for both
# tasks. Run from the repository root (the spec paths are relative to it), e.g.:
#   taskgrasp -m +experiment=corpus hydra/launcher=joblib hydra.launcher.n_jobs=2
#   taskgrasp-report multirun/ --by object,instance,task
defaults:
  - override /object: mesh
task:
  also_judge: [handover, tool_use]
output:
  scene_png: false
  candidates_png: false
  cloud_ply: false
hydra:
  sweeper:
    params:
      object.spec: tests/data/corpus/specs/mug.yaml,tests/data/corpus/specs/jug.yaml,tests/data/corpus/specs/ladle.yaml,tests/data/corpus/specs/mallet.yaml,tests/data/corpus/specs/screwdriver.yaml,tests/data/corpus/specs/scrub_brush.yaml,tests/data/corpus/specs/dustpan.yaml
      seed: range(0,10)
      task: handover,tool_use
