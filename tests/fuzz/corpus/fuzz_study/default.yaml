# The default study, spelled out for the keys people change most often.
# Every key is optional: an absent key keeps its default, so this file loads
# to exactly the same study as an empty-of-changes run. `kneebench config
# --defaults` prints every key with its unit and range; docs/study.md explains them.
name: default

design:
  name: generic-uc-size4          # parametric generic ultra-congruent design, size 4
  parametric:
    sagittal_conformity: 0.92     # femoral / insert sagittal radius, (0, 1]
    coronal_conformity: 0.95      # femoral / insert coronal radius, (0, 1]

materials:
  pe_youngs_modulus_MPa: 600      # UHMWPE E, > 0
  pe_poisson_ratio: 0.46          # UHMWPE nu, [0, 0.5)
  contact_law: linear             # linear | nonlinear
  friction: 0.05                  # Coulomb coefficient, >= 0

soft_tissue:
  patellar_tendon_stiffness_N_per_mm: 500   # both halves together, > 0
  patella_height_offset_mm: 0               # + alta, - baja
  collateral_stiffness_N_per_mm: 60         # each of MCL and LCL, >= 0

loads:
  cycles:                         # run in this order
    - cycle: kneebend
    - cycle: sitdown
    - cycle: standup
  ground_reaction_N: 490.5        # F^G
  steps: 600                      # per cycle, >= 10

solver:
  mode: rigid                     # rigid | deformable

outputs:
  render: true
