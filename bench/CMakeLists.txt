# bench/: benchmark programs that print their figures (not part of ctest).

add_executable(bench_distance bench_distance.c)
target_link_libraries(bench_distance PRIVATE kb_geometry kb_study kb_core)
set_target_properties(bench_distance PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
add_executable(bench_solver bench_solver.c)
target_link_libraries(bench_solver PRIVATE kb_model)
set_target_properties(bench_solver PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)

# Each stage owns its own bench fragment (optional until it exists).
include(${CMAKE_CURRENT_SOURCE_DIR}/render.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/report.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/fe.cmake OPTIONAL)

# building an imported implant (the GC4 CAD meshes): time and field accuracy
add_executable(bench_implant_import bench_implant_import.c)
target_link_libraries(bench_implant_import PRIVATE kb_geometry kb_study kb_core)
set_target_properties(bench_implant_import PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)

# the landmark figures of docs/geometry.md (docs/img/landmarks-*.png)
pkg_check_modules(KB_FIG_CAIRO REQUIRED IMPORTED_TARGET cairo)
add_executable(landmark_figure landmark_figure.c)
target_link_libraries(landmark_figure PRIVATE kb_geometry kb_study kb_core PkgConfig::KB_FIG_CAIRO)
set_target_properties(landmark_figure PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
