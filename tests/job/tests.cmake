# tests/job/tests.cmake - the job layer: parameter studies (job/kb_sweep.h,
# job/kb_job.h, cli/cmd_sweep.c) and the fork pool (job/kb_pool.h).
if(TARGET kb_job)
  kb_add_test(test_pool SOURCES job/test_pool.c LIBS kb_job TIMEOUT 60)
endif()
if(TARGET kb_sweep)
  kb_add_test(test_sweep SOURCES job/test_sweep.c LIBS kb_sweep kb_geometry kb_study TIMEOUT 300)
endif()
if(TARGET kneebench)
  # a 2x2 sweep end to end: summary, a failing member, resume, kill + resume
  add_test(NAME test_sweep_cli
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/job/test_sweep.sh $<TARGET_FILE:kneebench> ${CMAKE_SOURCE_DIR})
  set_tests_properties(test_sweep_cli PROPERTIES TIMEOUT 600)
  # the MPI path with 2 ranks gives the summary of --jobs 2 (skipped without MPI)
  add_test(NAME test_sweep_mpi
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/job/test_sweep.sh $<TARGET_FILE:kneebench> ${CMAKE_SOURCE_DIR} mpi)
  set_tests_properties(test_sweep_mpi PROPERTIES TIMEOUT 600 SKIP_RETURN_CODE 77)
  # killing the sweep's parent (SIGKILL) leaves no member worker running
  add_test(NAME test_sweep_kill
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/job/test_sweep_kill.sh $<TARGET_FILE:kneebench>)
  set_tests_properties(test_sweep_kill PROPERTIES TIMEOUT 300)
endif()
