name: imported
design:
  name: cad-test
  femur:
    file: meshes/femur.stl
    units: m
    translation_mm: [1.5, -2, 0.25]
    rotation_deg: [0, 0, 90]
  insert:
    file: /abs/insert.stl
  landmarks:
    rotation_centre_mm: [0, 0, 35]
    mcl_femur_mm: [-40, 0, 30]
    lcl_femur_mm: [40, 0, 30]
