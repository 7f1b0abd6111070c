# Plan only: the grasp is written to grasp.json (and grasp_on_cloud.png) for a robot program.
name: none
