# The simulator (the `sim` group's backend) builds the scene and renders the rig's views.
name: simulator
