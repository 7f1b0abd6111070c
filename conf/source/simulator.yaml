# The simulator (the `sim` group's backend) builds the scene and renders the rig's views.
name: simulator
# Masks as a robot gets them: segmented from the depth (support plane + clustering,
# taskgrasp_core.segmentation; source.segmentation.* as for a capture). `simulator` hands the
# detector and the fusion the simulator's ground-truth masks instead (an ablation).
masks: segment
