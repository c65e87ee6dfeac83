# A design imported from CAD meshes. Relative paths are resolved against the
# directory of this file (examples/), not the working directory, so the
# meshes below are examples/meshes/*.stl. The meshes are not shipped: put
# your own there (any assimp format; STL, OBJ, PLY).
name: imported-meshes

design:
  name: my-cad-design
  femur:
    file: meshes/femur.stl
    units: mm                        # mm | m (m is scaled by 1000)
    translation_mm: [0, 0, 0]        # pose applied after scaling: x' = R x + t
    rotation_deg: [0, 0, 0]          # about x, then y, then z
  insert:
    file: meshes/insert.stl
    units: mm
  patella:
    file: meshes/patella.stl
    units: mm
    translation_mm: [0, 38, 25]
  # Landmarks are optional: each one given here overrides the rule that finds it
  # from the meshes (docs/geometry.md, "Landmarks from meshes"; frames: docs/study.md).
  landmarks:
    rotation_centre_mm: [0, 0, 35]       # C, femur frame
    mcl_femur_mm: [-38, 0, 35]           # medial epicondyle, femur frame
    lcl_femur_mm: [38, 0, 35]            # lateral epicondyle, femur frame
    mcl_tibia_mm: [-36, -5, -45]         # MCL tibial attachment, tibia frame
    lcl_tibia_mm: [38, -12, -40]         # LCL attachment (fibular head), tibia frame
    tibial_tubercle_mm: [5, 30, -35]     # patellar tendon insertion, tibia frame
    quadriceps_origin_mm: [-8, 20, 250]  # femur frame
    patella_centre_mm: [0, 40, 30]       # neutral button centre, femur frame
