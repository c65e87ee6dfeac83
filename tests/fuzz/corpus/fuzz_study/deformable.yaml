# The deformable insert (docs/deformable.md): the polyethylene insert is a
# finite-element continuum (bilinear elastoplastic, yield 25 MPa, its base
# tied to the tibia, the femoral component rigid, augmented-Lagrangian
# contact with friction 0.05) instead of the elastic foundation. Same 12
# unknowns, residual and outputs as the rigid mode, plus per-face von Mises
# stress and plastic strain and the volume fields in state.h5/state.xdmf.
# The patellofemoral contact stays elastic foundation.
#   kneebench run examples/deformable.yaml --cycle kneebend
# The FE insert takes ~12-15 s to build (once per cycle) and ~1.3 GB; the
# 600-step knee bend ~70 s on 2 cores.
name: deformable

solver:
  mode: deformable

materials:
  pe_youngs_modulus_MPa: 600
  pe_poisson_ratio: 0.46
  pe_yield_stress_MPa: 25
  pe_tangent_modulus_MPa: 50
  friction: 0.05

loads:
  cycles:
    - cycle: kneebend
