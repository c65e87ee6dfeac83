design:
  femur:
    units: cm
