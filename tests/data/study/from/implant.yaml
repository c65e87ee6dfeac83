# design.from target: a design block (and a key outside it, which a study
# that takes the design from here does not take)
name: implant
design:
  name: cad-from
  femur:
    file: meshes/femur.stl
    units: m
    translation_mm: [1.5, -2, 0.25]
  insert:
    file: /abs/insert.stl
  landmarks:
    rotation_centre_mm: [0, 0, 35]
materials:
  friction: 0.2
