# bench/render.cmake - the renderer's benchmark (owned by render/).
if(TARGET kb_render)
  add_executable(bench_render ${CMAKE_CURRENT_SOURCE_DIR}/bench_render.c)
  target_include_directories(bench_render PRIVATE ${CMAKE_SOURCE_DIR}/render)
  target_link_libraries(bench_render PRIVATE kb_render kb_state)
  set_target_properties(bench_render PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
endif()
