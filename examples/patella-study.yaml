# The paper's patella study (docs/model.md section 9, its Figs. 8-11): patellar
# tendon stiffness x patella height on the knee bend, 4 x 7 = 28 members.
# Run it with `kneebench sweep examples/patella-study.yaml` (docs/sweep.md):
# out/patella-study/summary.csv and out/patella-study/member-NNN/kneebend/.
name: patella-study

# The study's metrics are patellar kinematics and the PF force, which are
# mesh-converged far below this density: over 1 to 12 triangles/mm2 the
# knee bend's peak patellar flexion, spin, tilt and shift stay within
# 0.15 deg / 0.03 mm and the peak PF force within 5 N of the finest mesh
# (docs/sweep.md). 2 instead of the default 3 cuts the solve time by 40 %; use
# the default for contact pressures.
design:
  parametric:
    articular_density_per_mm2: 2

loads:
  cycles:
    - cycle: kneebend         # the downward half gives the patellar peaks

outputs:
  render: false               # `kneebench sweep --render` renders every member

sweep:
  grid:                       # full factorial, the first key varies slowest
    soft_tissue.patellar_tendon_stiffness_N_per_mm: [300, 500, 1000, 2000]
    soft_tissue.patella_height_offset_mm: {from: -6, to: 6, step: 2}   # baja .. alta
