# The nonlinear elastic-foundation contact law instead of the linear one
# (compare peak insert pressures with examples/default.yaml).
name: nonlinear-contact

materials:
  contact_law: nonlinear
  pe_youngs_modulus_MPa: 600
  pe_poisson_ratio: 0.46

solver:
  max_iterations: 80            # the nonlinear law can need more Newton iterations
  force_tolerance_N: 0.01

outputs:
  pressure_scale_MPa: 30        # a fixed colour bar so runs can be compared side by side
