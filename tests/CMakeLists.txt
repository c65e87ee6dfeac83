# tests/ mirrors the source folders. Every test is a cmocka program registered
# with CTest; kb_add_test(NAME SOURCES ... LIBS ...) adds one.
pkg_check_modules(CMOCKA REQUIRED IMPORTED_TARGET cmocka)

function(kb_add_test name)
  cmake_parse_arguments(T "" "TIMEOUT" "SOURCES;LIBS;ARGS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR}/tests)
  target_link_libraries(${name} PRIVATE ${T_LIBS} kb_core PkgConfig::CMOCKA)
  target_compile_definitions(${name} PRIVATE
    KB_SOURCE_DIR="${CMAKE_SOURCE_DIR}" KB_BINARY_DIR="${CMAKE_BINARY_DIR}")
  add_test(NAME ${name} COMMAND ${name} ${T_ARGS} WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
  if(T_TIMEOUT)
    set_tests_properties(${name} PROPERTIES TIMEOUT ${T_TIMEOUT})
  else()
    set_tests_properties(${name} PROPERTIES TIMEOUT 120)
  endif()
endfunction()

# --- core ---
kb_add_test(test_core SOURCES core/test_core.c)
kb_add_test(test_csv SOURCES core/test_csv.c)

# --- study ---
kb_add_test(test_study SOURCES solver/study/test_study.c LIBS kb_study)
# docs/study.md has a row for every key of `config --defaults`, with its default (python3)
add_test(NAME test_study_doc COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/solver/study/test_study_doc.sh $<TARGET_FILE:kneebench> ${CMAKE_SOURCE_DIR})

# --- loads ---
pkg_check_modules(XLSXWRITER REQUIRED IMPORTED_TARGET xlsxwriter)
kb_add_test(test_loads SOURCES solver/loads/test_loads.c LIBS kb_loads PkgConfig::XLSXWRITER)
kb_add_test(test_loads_etibia SOURCES solver/loads/test_loads_etibia.c LIBS kb_loads)

# --- geometry ---
kb_add_test(test_geometry SOURCES solver/geometry/test_geometry.c LIBS kb_geometry kb_study TIMEOUT 300)
# the smooth (Phong) mesh distance of the imported femur: sphere and box meshes (~1 s)
kb_add_test(test_mesh_distance SOURCES solver/geometry/test_mesh_distance.c LIBS kb_geometry)

# --- model ---
kb_add_test(test_model SOURCES solver/model/test_model.c LIBS kb_model TIMEOUT 300)

# --- fe (tests/solver/fe/tests.cmake) ---
include(${CMAKE_CURRENT_SOURCE_DIR}/solver/fe/tests.cmake)

# --- job: parameter studies (tests/job/tests.cmake) ---
include(${CMAKE_CURRENT_SOURCE_DIR}/job/tests.cmake)

# --- state ---
kb_add_test(test_state SOURCES state/test_state.c LIBS kb_state)
kb_add_test(test_metrics SOURCES state/test_metrics.c LIBS kb_state
            ARGS ${CMAKE_SOURCE_DIR}/docs/model.md)
# ParaView opens a rigid and a deformable run (skipped, exit 77, without pvbatch or Xvfb;
# 40-100 s when ParaView is installed, measured on a loaded 2-core machine)
add_test(NAME test_paraview COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/state/test_paraview.sh
         $<TARGET_FILE:kneebench> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_paraview PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900 RUN_SERIAL TRUE)

# --- render (tests/render/tests.cmake, owned by render/) ---
include(${CMAKE_CURRENT_SOURCE_DIR}/render/tests.cmake OPTIONAL)

# --- report (tests/report/tests.cmake, owned by report/) ---
include(${CMAKE_CURRENT_SOURCE_DIR}/report/tests.cmake OPTIONAL)

# --- cli (end-to-end through build/kneebench) ---
add_test(NAME test_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_cli.sh $<TARGET_FILE:kneebench> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_cli PROPERTIES TIMEOUT 300)
# the README's main command end to end (solve, verify, render, report)
add_test(NAME test_default_job COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_default_job.sh $<TARGET_FILE:kneebench>)
set_tests_properties(test_default_job PROPERTIES TIMEOUT 900)
# a deformable study end to end (FE insert + rigid baseline, vonmises view, comparison report)
add_test(NAME test_deformable_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_deformable_cli.sh $<TARGET_FILE:kneebench> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_deformable_cli PROPERTIES TIMEOUT 900)
# imported designs end to end (LONG, ~1-3 min): the parametric design read back from STL, OBJ
# and PLY without landmarks and a mixed design agree with the parametric run within 2 %
add_test(NAME test_imported_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_imported_cli.sh $<TARGET_FILE:kneebench> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_imported_cli PROPERTIES TIMEOUT 900)
# the GC4 implant with only its pose (LONG, ~1-3 min): repair, mesh rules, the knee bend 601/601
add_test(NAME test_gc4_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_gc4_cli.sh $<TARGET_FILE:kneebench> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_gc4_cli PROPERTIES TIMEOUT 900)
add_test(NAME test_relax_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_relax_cli.sh $<TARGET_FILE:kneebench> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_relax_cli PROPERTIES TIMEOUT 600)
# failure modes end to end: --force, config --check, two runs into one --out, killed runs, a full disk
add_test(NAME test_reliability COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_reliability.sh $<TARGET_FILE:kneebench> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_reliability PROPERTIES TIMEOUT 600)
# MEASURED loads end to end: loads convert --format etibia, validate on one full
# GC4 squat repetition (600 steps, ~30-60 s), numbers checked independently (python3)
add_test(NAME test_validate_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_validate_cli.sh $<TARGET_FILE:kneebench> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_validate_cli PROPERTIES TIMEOUT 600)
