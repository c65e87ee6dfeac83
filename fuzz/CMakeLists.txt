# fuzz/: one target per parser (kb_fuzz.h). With -DKB_FUZZ=ON (clang) each is
# a libFuzzer program (scripts/fuzz.sh runs them for a bounded time); in any
# build each is also a replay program that CTest runs over the seed corpus
# tests/fuzz/corpus/<target>/ and the crash regressions tests/fuzz/crashes/<target>/.
add_library(kb_fuzz_util STATIC kb_fuzz.c)
target_include_directories(kb_fuzz_util PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kb_fuzz_util PUBLIC kb_core)

add_custom_target(fuzz_all)

function(kb_add_fuzz name)
  cmake_parse_arguments(F "" "" "LIBS" ${ARGN})
  add_executable(${name} ${name}.c)
  target_link_libraries(${name} PRIVATE kb_fuzz_util ${F_LIBS} kb_core)
  if(KB_FUZZ)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  else()
    target_sources(${name} PRIVATE replay_main.c)
  endif()
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  add_dependencies(fuzz_all ${name})
  if(KB_BUILD_TESTS)
    set(corpus ${CMAKE_SOURCE_DIR}/tests/fuzz/corpus/${name})
    set(crashes ${CMAKE_SOURCE_DIR}/tests/fuzz/crashes/${name})
    if(KB_FUZZ)
      # libFuzzer: -runs=0 executes the given corpora once and stops
      add_test(NAME ${name}_replay COMMAND ${name} -runs=0 ${corpus} ${crashes})
    else()
      add_test(NAME ${name}_replay COMMAND ${name} ${corpus} ${crashes})
    endif()
    set_tests_properties(${name}_replay PROPERTIES TIMEOUT 120 LABELS fuzz)
  endif()
endfunction()

pkg_check_modules(FUZZ_LIBZIP REQUIRED IMPORTED_TARGET libzip)
kb_add_fuzz(fuzz_csv)
kb_add_fuzz(fuzz_study LIBS kb_study)
kb_add_fuzz(fuzz_loads_csv LIBS kb_loads)
kb_add_fuzz(fuzz_loads_akf LIBS kb_loads)
kb_add_fuzz(fuzz_loads_xlsx LIBS kb_loads PkgConfig::FUZZ_LIBZIP)
kb_add_fuzz(fuzz_loads_etibia LIBS kb_loads)
kb_add_fuzz(fuzz_mesh LIBS kb_geometry)
kb_add_fuzz(fuzz_state LIBS kb_state)
# assimp's own leaks (lsan.supp) are matched by library name: full stacks
if(KB_BUILD_TESTS)
  set_tests_properties(fuzz_mesh_replay PROPERTIES ENVIRONMENT
    "ASAN_OPTIONS=detect_leaks=1:fast_unwind_on_malloc=0")
endif()
