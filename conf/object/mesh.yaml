# An external mesh described by an object spec file (YAML); see docs/objects.md.
name: mesh
spec: ???
instance: ""  # empty: the spec's name (object.instance=NAME renames it)
seed: 0
scale_range: [1.0, 1.0]
yaw_range_deg: [-180.0, 180.0]
xy_jitter_m: 0.03
