materials:
  pe_youngs_modulus_MPa: 600
  frction: 0.1
