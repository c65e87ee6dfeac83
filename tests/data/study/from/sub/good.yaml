# the design of ../implant.yaml, two keys of its own over it
name: from-good
design:
  from: ../implant.yaml
  name: own-name
  femur:
    units: mm
  patella:
    file: meshes/patella.stl
