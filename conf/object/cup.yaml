# cup from the object library; instance canonical_0..2 or random (with object.seed).
# canonical_1 by default: canonical_0 is the shipped exemplar's object (its task models were
# fitted on it), so a bare trial runs on an object its model never saw.
name: cup
instance: canonical_1
seed: 0
scale_range: [1.0, 1.0]
yaw_range_deg: [-180.0, 180.0]
xy_jitter_m: 0.03
