design:
  parametric:
    sagittal_conformity: 1.2
