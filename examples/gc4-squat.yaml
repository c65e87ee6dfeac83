# Grand Challenge subject JW, two-leg squat: MEASURED in vivo loads (eTibia
# instrumented tray; data/gc4/README.md). Each knee bend of the trial is one
# cycle, solved at the subject's own body weight (654.3 N, from the load
# files); the report compares the predicted medial/lateral axial forces with
# the measured ones (docs/validation.md).
#
# The load files are converted from the raw trial (relative paths below are
# resolved against examples/):
#   kneebench loads convert data/gc4/jw_2legsquat1_knee_forces.csv --format etibia \
#       --cycle kneebend --out out/validate/gc4-squat/loads
# `kneebench validate` does that, runs this study, renders and reports it.
#
# Implant: the subject's own, the GC4 eTibia CAD meshes with only their pose:
# the design block of examples/gc4-implant.yaml (design.from, docs/study.md).
# `kneebench validate --design STUDY.yaml` takes another (a study without a
# design block: the built-in parametric design, for comparison).
name: gc4-squat

design:
  from: gc4-implant.yaml

loads:
  cycles:
    - {cycle: kneebend, file: ../out/validate/gc4-squat/loads/kneebend-1.csv, label: kneebend-1}
    - {cycle: kneebend, file: ../out/validate/gc4-squat/loads/kneebend-2.csv, label: kneebend-2}
    - {cycle: kneebend, file: ../out/validate/gc4-squat/loads/kneebend-3.csv, label: kneebend-3}
    - {cycle: kneebend, file: ../out/validate/gc4-squat/loads/kneebend-4.csv, label: kneebend-4}
