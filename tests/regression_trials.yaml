# The regression trials' expected verdicts: written by `python tests/regression.py
# --write` (see its docstring), asserted by tests/test_regression_trials.py. When a
# verdict changes on purpose, rewrite this file in the same commit and say why.
# MuJoCo's hammer held by its handle (tool use) held with no seed of 0-9 on
# canonical_1 or canonical_2 (the handle slips out of the pads): its row records
# that (the unseen-shapes issue is about such grasps).
trials:
- {sim: mujoco, object: brush, task: handover, seed: 0, stable: true, suitable: true, parts: [block]}
- {sim: mujoco, object: brush, task: tool_use, seed: 0, stable: true, suitable: true, parts: [handle]}
- {sim: mujoco, object: cup, task: handover, seed: 0, stable: true, suitable: true, parts: [body]}
- {sim: mujoco, object: cup, task: pour, seed: 6, stable: true, suitable: true, parts: [cup_handle]}
- {sim: mujoco, object: dustpan, task: handover, seed: 0, stable: true, suitable: true, parts: [pan]}
- {sim: mujoco, object: dustpan, task: tool_use, seed: 2, stable: true, suitable: true, parts: [handle]}
- {sim: mujoco, object: hammer, task: handover, seed: 2, stable: true, suitable: true, parts: [face, head]}
- {sim: mujoco, object: hammer, task: tool_use, seed: 9, instance: canonical_2, stable: false, suitable: true, parts: [handle]}
- {sim: mujoco, object: screwdriver, task: handover, seed: 0, stable: true, suitable: true, parts: [shaft]}
- {sim: mujoco, object: screwdriver, task: tool_use, seed: 0, stable: true, suitable: true, parts: [handle]}
- {sim: mujoco, object: spoon, task: handover, seed: 0, stable: true, suitable: true, parts: [bowl]}
- {sim: mujoco, object: spoon, task: tool_use, seed: 0, stable: true, suitable: true, parts: [handle]}
- {sim: pybullet, object: brush, task: handover, seed: 0, stable: true, suitable: true, parts: [block, bristles]}
- {sim: pybullet, object: brush, task: tool_use, seed: 0, stable: true, suitable: true, parts: [handle]}
- {sim: pybullet, object: cup, task: handover, seed: 0, stable: true, suitable: true, parts: [body, rim]}
- {sim: pybullet, object: cup, task: pour, seed: 0, stable: true, suitable: true, parts: [body, cup_handle]}
- {sim: pybullet, object: dustpan, task: handover, seed: 0, stable: true, suitable: true, parts: [pan]}
- {sim: pybullet, object: dustpan, task: tool_use, seed: 6, instance: canonical_2, stable: true, suitable: true, parts: [handle]}
- {sim: pybullet, object: hammer, task: handover, seed: 3, stable: true, suitable: true, parts: [face, head]}
- {sim: pybullet, object: hammer, task: tool_use, seed: 0, stable: true, suitable: true, parts: [handle]}
- {sim: pybullet, object: screwdriver, task: handover, seed: 0, stable: true, suitable: true, parts: [shaft, tip]}
- {sim: pybullet, object: screwdriver, task: tool_use, seed: 0, stable: true, suitable: true, parts: [handle]}
- {sim: pybullet, object: spoon, task: handover, seed: 0, stable: true, suitable: true, parts: [bowl]}
- {sim: pybullet, object: spoon, task: tool_use, seed: 0, stable: true, suitable: true, parts: [handle]}
