cmake_minimum_required(VERSION 3.18)
project(kneebench VERSION 0.1.0 LANGUAGES C CXX)

# ---------------------------------------------------------------- options
option(KB_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(KB_BUILD_TESTS "Build the unit and integration tests" ON)
option(KB_FUZZ "Build the fuzz targets as libFuzzer programs (needs clang; see docs/reliability.md)" OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_C_FLAGS_RELWITHDEBINFO "-O3 -g")

add_compile_options(-Wall -Wextra)
if(KB_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(KB_FUZZ)
  if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "KB_FUZZ needs clang: cmake -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14")
  endif()
  # coverage instrumentation and ASan/UBSan for every library; the fuzz
  # programs add the libFuzzer runtime (build only them: --target fuzz_all)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# ---------------------------------------------------------------- version
execute_process(COMMAND git rev-parse --short=12 HEAD
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR} OUTPUT_VARIABLE KB_GIT_REVISION
  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT KB_GIT_REVISION)
  set(KB_GIT_REVISION "unknown")
endif()

# ---------------------------------------------------------------- dependencies
find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
find_library(KB_LIBM m)

# ---------------------------------------------------------------- stages
add_subdirectory(core)
add_subdirectory(state)
add_subdirectory(solver)
add_subdirectory(render)
add_subdirectory(report)
add_subdirectory(job)
add_subdirectory(cli)

if(KB_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
add_subdirectory(fuzz)
add_subdirectory(bench)
