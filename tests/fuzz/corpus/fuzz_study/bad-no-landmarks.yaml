design:
  femur:
    file: f.stl
