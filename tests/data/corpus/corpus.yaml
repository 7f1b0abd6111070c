# The mesh corpus (docs/objects.md, "Mesh corpus"): meshes no generator of this repository
# made, each with where it comes from, its defect, and what loading it must give.
#
#   file       path under tests/data/corpus/ (generated: made at test time, not committed)
#   source     where it comes from; tools/make_corpus.py rewrites modelled/ and damaged/
#   defect     what is wrong with it (none: a control)
#   reference  file whose volume is the true one (self: the file itself, closed), or null
#   spec       a spec under specs/ that loads it as an object of a class, or null
#   expect     closed: repaired into a closed solid; fallback: cannot be closed, loads with
#              its convex hull standing in for mass and collision (a warning); error: a
#              ConfigError whose message matches the regular expression `error`
meshes:
  # ---- shipped in pybullet_data (copied as they are) --------------------------------------
  mug:
    file: pybullet/mug.obj
    source: pybullet_data objects/mug.obj
    defect: 24 open edges where the handle meets the body; the handle is a second body sunk into the wall
    reference: null
    spec: specs/mug.yaml
    expect: closed
  mug_col:
    file: pybullet/mug_col.obj
    source: pybullet_data objects/mug_col.obj
    defect: 102 pieces, open and overlapping, edges shared by 3 or 4 triangles, 48 repeated triangles
    reference: null
    spec: null
    expect: closed
  lego:
    file: pybullet/lego.obj
    source: pybullet_data lego/lego.obj
    defect: 38 pieces, 25 edges shared by 3 or 4 triangles (the hand-written repair's KeyError)
    reference: null
    spec: null
    expect: closed
  hokuyo:
    file: pybullet/hokuyo.obj
    source: pybullet_data racecar/meshes/hokuyo.obj
    defect: 252 pieces, 21 edges shared by 3 triangles, 242 degenerate or repeated triangles (KeyError before)
    reference: null
    spec: null
    expect: closed
  l_finger:
    file: pybullet/l_finger.stl
    source: pybullet_data l_finger.stl
    defect: unmerged STL; a hole whose rim touches itself at a vertex (trimesh's fans cannot close it)
    reference: null
    spec: null
    expect: fallback
  l_finger_tip:
    file: pybullet/l_finger_tip.stl
    source: pybullet_data l_finger_tip.stl
    defect: unmerged STL; one 4-edge hole
    reference: null
    spec: null
    expect: closed
  kuka_link_1:
    file: pybullet/kuka_link_1.stl
    source: pybullet_data kuka_iiwa/meshes/link_1.stl
    defect: unmerged STL; holes touching at vertices
    reference: null
    spec: null
    expect: closed
  kuka_link_7:
    file: pybullet/kuka_link_7.stl
    source: pybullet_data kuka_iiwa/meshes/link_7.stl
    defect: 3 pieces, 39 holes (272 open edges)
    reference: null
    spec: null
    expect: closed
  husky_bumper:
    file: pybullet/husky_bumper.stl
    source: pybullet_data husky/meshes/bumper.stl
    defect: unmerged STL; 31 holes, 3 overlapping pieces
    reference: null
    spec: null
    expect: closed
  panda_link6_collision:
    file: pybullet/panda_link6_collision.obj
    source: pybullet_data franka_panda/meshes/collision/link6.obj
    defect: 34 open pieces, holes touching at vertices, edges shared by 3 triangles
    reference: null
    spec: null
    expect: fallback
  laikago_upper_leg_lores:
    file: pybullet/laikago_upper_leg_lores.obj
    source: pybullet_data laikago/upper_leg_left_lores.obj
    defect: 3 closed pieces that overlap (edge checks pass per piece; the sum of volumes is too large)
    reference: null
    spec: null
    expect: closed
  microtaur_frame:
    file: pybullet/microtaur_frame.stl
    source: pybullet_data quadruped/microtaur/fr13_s102_lowerscaled.stl
    defect: unmerged STL; 13 pieces, 24 holes
    reference: null
    spec: null
    expect: closed
  pr2_gripper_tip:
    file: pybullet/pr2_gripper_tip.stl
    source: pybullet_data gripper/meshes/l_gripper_tip_scaled.stl
    defect: unmerged STL; one 3-edge hole
    reference: null
    spec: null
    expect: closed
  duck_vhacd:
    file: pybullet/duck_vhacd.obj
    source: pybullet_data duck_vhacd.obj
    defect: 5 closed convex pieces (a V-HACD result)
    reference: self
    spec: null
    expect: closed
  teddy_vhacd:
    file: pybullet/teddy_vhacd.obj
    source: pybullet_data teddy2_VHACD_CHs.obj
    defect: 15 closed convex pieces that overlap
    reference: self
    spec: null
    expect: closed
  toy_cube:
    file: pybullet/toy_cube.obj
    source: pybullet_data toys/cube.obj
    defect: every triangle listed twice, its vertices unmerged
    reference: self
    spec: null
    expect: closed
  torus:
    file: pybullet/torus.obj
    source: pybullet_data torus/torus_textured.obj
    defect: none (genus 1; its .mtl not copied)
    reference: self
    spec: null
    expect: closed
  bunny:
    file: pybullet/bunny.obj
    source: pybullet_data bunny.obj
    defect: none
    reference: self
    spec: null
    expect: closed
  random_000:
    file: pybullet/random_000.obj
    source: pybullet_data random_urdfs/000/000.obj
    defect: 5 closed pieces touching
    reference: self
    spec: null
    expect: closed
  cloth:
    file: pybullet/cloth.obj
    source: pybullet_data cloth_z_up.obj
    defect: a flat open sheet (no thickness)
    reference: null
    spec: null
    expect: error
    error: "cannot be closed: 1 component.*16 open edge.*its convex hull encloses no volume"
  # ---- modelled by hand (tools/make_corpus.py, manifold3d CSG) ----------------------------
  ladle:
    file: modelled/ladle.stl
    source: tools/make_corpus.py ladle() (binary STL, mm)
    defect: none
    reference: self
    spec: specs/ladle.yaml
    expect: closed
  jug:
    file: modelled/jug.ply
    source: tools/make_corpus.py jug() (binary PLY, m)
    defect: none
    reference: self
    spec: specs/jug.yaml
    expect: closed
  mallet:
    file: modelled/mallet.obj
    source: tools/make_corpus.py mallet() (OBJ groups, cm)
    defect: none
    reference: self
    spec: specs/mallet.yaml
    expect: closed
  scrub_brush:
    file: modelled/scrub_brush.glb
    source: tools/make_corpus.py scrub_brush() (GLB nodes and materials, m, Y up)
    defect: 26 closed bodies that overlap (24 tufts sunk into the block, the handle into its end)
    reference: null
    spec: specs/scrub_brush.yaml
    expect: closed
  screwdriver:
    file: modelled/screwdriver.stl
    source: tools/make_corpus.py screwdriver() (ASCII STL, mm)
    defect: none
    reference: self
    spec: specs/screwdriver.yaml
    expect: closed
  dustpan:
    file: modelled/dustpan.obj
    source: tools/make_corpus.py dustpan() (OBJ, m)
    defect: 4 slivers (repeated corners after the boolean's output is rounded to 10 digits)
    reference: self
    spec: specs/dustpan.yaml
    expect: closed
  wrench:
    file: modelled/wrench.stl
    source: tools/make_corpus.py wrench() (binary STL, mm)
    defect: none (no class fits)
    reference: self
    spec: null
    expect: closed
  # ---- the shipped examples damaged on purpose (tools/make_corpus.py) ---------------------
  hammer_open_rims:
    file: damaged/hammer_open_rims.stl
    source: plugins/objects/specs/hammer_scan.stl, damaged
    defect: a hole whose rim touches itself at a vertex, a flap on an edge beside it (3 triangles on that edge)
    reference: ../../../plugins/objects/specs/hammer_scan.stl
    spec: specs/hammer_open_rims.yaml
    expect: closed
  brush_flipped:
    file: damaged/brush_flipped.stl
    source: plugins/objects/specs/brush_ascii.stl, damaged
    defect: 12 % of the triangles wound the other way
    reference: ../../../plugins/objects/specs/brush_ascii.stl
    spec: specs/brush_flipped.yaml
    expect: closed
  spoon_duplicated:
    file: damaged/spoon_duplicated.obj
    source: plugins/objects/specs/spoon.obj, damaged
    defect: every 5th triangle listed twice, 40 listed once more the other way round
    reference: ../../../plugins/objects/specs/spoon.obj
    spec: specs/spoon_duplicated.yaml
    expect: closed
  cup_inside_out:
    file: damaged/cup_inside_out.glb
    source: plugins/objects/specs/cup.glb, damaged
    defect: an inside-out shell (every triangle wound inward)
    reference: ../../../plugins/objects/specs/cup.glb
    spec: specs/cup_inside_out.yaml
    expect: closed
  screwdriver_debris:
    file: damaged/screwdriver_debris.ply
    source: plugins/objects/specs/screwdriver.ply, damaged
    defect: three floating specks, two closed, one an open cap
    reference: null
    spec: specs/screwdriver_debris.yaml
    expect: closed
  dustpan_fin:
    file: damaged/dustpan_fin.gltf
    source: plugins/objects/specs/dustpan.gltf, damaged
    defect: a stray triangle on an edge of the floor (3 triangles on that edge; KeyError before)
    reference: ../../../plugins/objects/specs/dustpan.gltf
    spec: specs/dustpan_fin.yaml
    expect: closed
  hammer_100k:
    file: generated
    source: tools/make_corpus.py subdivided_hammer() from plugins/objects/specs/hammer_scan.stl
    defect: 116,224 triangles (the scan subdivided three times)
    reference: ../../../plugins/objects/specs/hammer_scan.stl
    spec: null
    expect: closed
