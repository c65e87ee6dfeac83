# A partial study: absent keys keep their defaults, present keys are literal.
name: partial-test
materials:
  friction: 0           # frictionless, taken literally
  contact_law: nonlinear
soft_tissue:
  patellar_tendon_stiffness_N_per_mm: 1000
  patella_height_offset_mm: 4
loads:
  cycles:
    - cycle: walking
      file: loads/walking.txt
      side: left
      body_weight_N: 750
    - cycle: standup
  steps: 120
solver:
  mode: deformable
outputs:
  render: false
  video_width: 640
  video_height: 480
