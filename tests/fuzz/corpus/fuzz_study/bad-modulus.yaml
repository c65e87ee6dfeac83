materials:
  pe_youngs_modulus_MPa: 0
