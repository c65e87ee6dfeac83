# solver/: the model, one room per subsystem, in dependency order. Each room is
# its own static library with one public header (its contract); a test links
# only the rooms it exercises. Sources are listed explicitly in each room.
#   study/     study files (libcyaml): every key, its default, its range
#   loads/     load cycles: CSV/AKF/xlsx readers and the synthetic stand-in
#   geometry/  parametric implant, CAD meshes, landmarks, distance queries
#   fe/        the deformable (finite-element) insert
#   model/     the rigid-body knee model, its Newton solver and the cycle run
#   verify/    the verification table (analytic, FD, symmetry, convergence)
add_subdirectory(study)
add_subdirectory(loads)
add_subdirectory(geometry)
add_subdirectory(fe)
add_subdirectory(model)
add_subdirectory(verify)
