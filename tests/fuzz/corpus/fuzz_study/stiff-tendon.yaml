# A stiffer patellar tendon with patella alta: how sensitive are the patellar
# contact force and the tibio-femoral kinematics to the extensor mechanism?
name: stiff-tendon

soft_tissue:
  patellar_tendon_stiffness_N_per_mm: 1000  # twice the default 500
  patella_height_offset_mm: 4               # patella alta, +4 mm

loads:
  cycles:                                   # the cycles the patella model handles
    - cycle: kneebend
    - cycle: sitdown
    - cycle: standup
