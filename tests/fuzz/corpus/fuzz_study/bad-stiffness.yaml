soft_tissue:
  collateral_stiffness_N_per_mm: -5
