design:
  parametric:
    patella_diameter_mm: 50
