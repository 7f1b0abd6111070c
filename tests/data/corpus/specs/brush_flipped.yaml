# brush_ascii.yaml on ../damaged/brush_flipped.stl: 12 % of the triangles wound the other way.
class: brush
name: corpus_brush_flipped
mesh: ../damaged/brush_flipped.stl
units: mm
keypoints:
  handle_start: [-86.44, 127.23, 54.00]
  handle_end: [34.80, 57.23, 44.01]
parts:
  default: handle
  regions:
    - part: block               # a box: size in mm, its centre and rpy in the mesh frame
      box:
        size: [130, 50, 18.5]
        pose: {xyz: [92.35, 24.00, 44.10], rpy: [0, 0, -0.523599]}
    - part: bristles
      box:
        size: [130, 50, 35.6]
        pose: {xyz: [91.05, 24.75, 17.20], rpy: [0, 0, -0.523599]}
mass_kg: 0.18
part_mass_kg: {bristles: 0.02}
friction: 0.55
collision: decompose
vhacd: {resolution: 100000, timeout_s: 60}
