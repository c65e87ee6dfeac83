# solver/model: the rigid-body knee model (12 unknowns), its Newton solver,
# the per-step outputs, the deformable-insert coupling and the cycle run.
add_library(kb_model STATIC
  kb_model.c
  kb_model_solve.c
  kb_model_clusters.c
  kb_model_output.c
  kb_model_fe.c
  kb_run.c
)
target_include_directories(kb_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kb_model PUBLIC kb_core kb_study kb_loads kb_geometry kb_fe kb_state)
