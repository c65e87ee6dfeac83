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

# --- study ---

# --- loads ---

# --- geometry ---

# --- model ---

# --- state ---

# --- cli (end-to-end through build/kneebench) ---
