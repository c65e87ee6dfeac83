# bench/report.cmake - the report's benchmark (owned by report/). It builds its
# input with the report tests' fixture writer (closed-form runs, render media).
if(TARGET kb_report)
  add_executable(bench_report ${CMAKE_CURRENT_SOURCE_DIR}/bench_report.c
                 ${CMAKE_SOURCE_DIR}/tests/report/report_fixture.c)
  target_include_directories(bench_report PRIVATE ${CMAKE_SOURCE_DIR}/tests/report)
  target_link_libraries(bench_report PRIVATE kb_report kb_cv)
  set_target_properties(bench_report PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
endif()
