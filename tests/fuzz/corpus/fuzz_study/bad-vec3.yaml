design:
  femur:
    translation_mm: [1, 2]
