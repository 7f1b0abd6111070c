# cup from the object library; instance canonical_0..2 or random (with object.seed).
name: cup
instance: canonical_0
seed: 0
scale_range: [1.0, 1.0]
yaw_range_deg: [-180.0, 180.0]
xy_jitter_m: 0.03
