# The Grand Challenge eTibia implant (subject JW, data/gc4/, licence in
# data/gc4/COPYRIGHT.txt) as CAD meshes, with only the pose that takes its
# GC frame (x posterior, y superior, z medial, metres) into kneebench's
# frames (docs/geometry.md). No landmarks: every one is found from the
# meshes by the rules of docs/geometry.md; `kneebench geometry` lists them
# with their sources (the patellar poles from the button's 36 mm width:
# +-22 mm). Relative paths are resolved against this file's directory
# (examples/). The loads are the built-in SYNTHETIC cycles: all three
# converge; the peak PF force is 3.6 BW (knee bend), 3.3 (sit down) and 4.2
# (stand up; docs/geometry.md, "Quadriceps wrap and peak PF"). The
# tibial tray is for the pictures only (the overview video): the contact
# model does not use it. examples/gc4-squat.yaml and gc4-chairrise.yaml run
# this design on the subject's MEASURED loads (design.from: this file).
name: gc4-implant

design:
  name: gc4-etibia
  femur:
    file: ../data/gc4/Femoral_Component.stl
    units: m
    rotation_deg: [90, 0, -90]         # about x, then y, then z
    translation_mm: [0, 4.0, 36.5]
  insert:
    file: ../data/gc4/Tibial_Insert.stl
    units: m
    rotation_deg: [90, 0, -90]
    translation_mm: [0, 6.0, -6.0]
  patella:
    file: ../data/gc4/Patellar_Button.stl
    units: m
    rotation_deg: [90, 0, -90]
    translation_mm: [0, 0, 0]
  tray:                                # display only: drawn in the overview
    file: ../data/gc4/Tibial_Tray.stl
    units: m
    rotation_deg: [90, 0, -90]         # the insert's pose: the tray sits under it
    translation_mm: [0, 6.0, -6.0]
