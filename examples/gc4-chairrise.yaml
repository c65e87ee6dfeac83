# Grand Challenge subject JW, chair rise: MEASURED in vivo loads (eTibia
# instrumented tray; data/gc4/README.md). Each of the 4 repetitions is a
# stand up (seated -> standing) and a sit down (standing -> seated), split at
# the standing flexion minimum and the seated maxima; each half is one cycle,
# solved at the subject's own body weight (654.3 N, from the load files). The
# report compares the predicted medial/lateral axial forces with the measured
# ones (docs/validation.md).
#
# The load files are converted from the raw trial (relative paths below are
# resolved against examples/):
#   kneebench loads convert data/gc4/jw_chairrise1_knee_forces.csv --format etibia \
#       --cycle standup --out out/validate/gc4-chairrise/loads
#   kneebench loads convert data/gc4/jw_chairrise1_knee_forces.csv --format etibia \
#       --cycle sitdown --out out/validate/gc4-chairrise/loads
# `kneebench validate` does that, runs this study, renders and reports it.
#
# Implant: the subject's own, the GC4 eTibia CAD meshes with only their pose:
# the design block of examples/gc4-implant.yaml (design.from, docs/study.md).
# `kneebench validate --design STUDY.yaml` takes another (a study without a
# design block: the built-in parametric design, for comparison).
name: gc4-chairrise

design:
  from: gc4-implant.yaml

loads:
  cycles:
    - {cycle: standup, file: ../out/validate/gc4-chairrise/loads/standup-1.csv, label: standup-1}
    - {cycle: sitdown, file: ../out/validate/gc4-chairrise/loads/sitdown-1.csv, label: sitdown-1}
    - {cycle: standup, file: ../out/validate/gc4-chairrise/loads/standup-2.csv, label: standup-2}
    - {cycle: sitdown, file: ../out/validate/gc4-chairrise/loads/sitdown-2.csv, label: sitdown-2}
    - {cycle: standup, file: ../out/validate/gc4-chairrise/loads/standup-3.csv, label: standup-3}
    - {cycle: sitdown, file: ../out/validate/gc4-chairrise/loads/sitdown-3.csv, label: sitdown-3}
    - {cycle: standup, file: ../out/validate/gc4-chairrise/loads/standup-4.csv, label: standup-4}
    - {cycle: sitdown, file: ../out/validate/gc4-chairrise/loads/sitdown-4.csv, label: sitdown-4}
