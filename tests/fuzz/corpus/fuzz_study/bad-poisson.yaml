materials:
  pe_poisson_ratio: 0.5
