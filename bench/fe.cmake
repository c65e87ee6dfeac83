# bench/fe.cmake - the deformable-insert benchmark (issue 7).
if(TARGET kb_fe)
  add_executable(bench_fe bench_fe.c)
  target_link_libraries(bench_fe PRIVATE kb_model kb_fe kb_geometry kb_study kb_core)
  set_target_properties(bench_fe PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
endif()
