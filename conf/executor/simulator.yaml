# The simulator executes the grasp in the scene it rendered (lift and hold, `execution.*`).
name: simulator
