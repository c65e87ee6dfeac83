add_executable(kneebench
  main.c
  cmd_default.c
  # --- command sources (one line each) ---
  cmd_geometry.c
  cmd_run.c
  cmd_verify.c
  cmd_loads.c
  cmd_config.c
  cmd_render.c
  cmd_report.c
  cmd_sweep.c
  cmd_validate.c
)
target_include_directories(kneebench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kneebench PRIVATE
  kb_core
  # --- stage libraries (one line each) ---
  kb_geometry
  kb_model
  kb_verify
  kb_loads
  kb_study
  kb_render
  kb_report
  kb_sweep
  kb_job
  kb_preflight
)
set_target_properties(kneebench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
