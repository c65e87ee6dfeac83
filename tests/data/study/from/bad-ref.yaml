design:
  name: bad-ref
  femur:
    units: cm
