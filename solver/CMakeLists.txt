# solver/: the model. Each module is its own static library so that a test
# links only what it exercises. Sources are listed explicitly.

# --- study (study files, libcyaml) ---
pkg_check_modules(CYAML REQUIRED IMPORTED_TARGET libcyaml)
pkg_check_modules(YAML REQUIRED IMPORTED_TARGET yaml-0.1)
add_library(kb_study STATIC
  kb_study_defaults.c
  kb_study.c
  kb_study_schema.c
)
target_include_directories(kb_study PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kb_study PUBLIC kb_core PRIVATE PkgConfig::CYAML PkgConfig::YAML)

# --- loads (load cycles: readers and the synthetic stand-in) ---
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)
pkg_check_modules(LIBXML2 REQUIRED IMPORTED_TARGET libxml-2.0)
add_library(kb_loads STATIC
  kb_loads.c
  kb_loads_csv.c
  kb_loads_akf.c
  kb_loads_xlsx.c
  kb_loads_synth.c
)
target_include_directories(kb_loads PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kb_loads PUBLIC kb_core kb_study PRIVATE PkgConfig::LIBZIP PkgConfig::LIBXML2)

# --- geometry (parametric implant, meshes, distance queries) ---
pkg_check_modules(ASSIMP REQUIRED IMPORTED_TARGET assimp)
add_library(kb_geometry STATIC
  kb_geometry_parametric.c
  kb_geometry_parts.c
  kb_geometry_landmarks.c
  kb_geometry_mesh.c
  kb_implant.c
  kb_distance.c
  kb_mesh_io.c
  kb_mesh_distance.c
)
target_include_directories(kb_geometry PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kb_geometry PUBLIC kb_core kb_study PRIVATE PkgConfig::ASSIMP Threads::Threads ${KB_LIBM})

# --- model (rigid-body equilibrium solver) ---
if(TARGET kb_geometry AND TARGET kb_loads AND TARGET kb_state)
add_library(kb_model STATIC
  kb_model.c
  kb_model_solve.c
  kb_model_clusters.c
  kb_model_output.c
  kb_model_fe.c
  kb_run.c
  kb_verify.c
)
target_include_directories(kb_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kb_model PUBLIC kb_core kb_study kb_loads kb_geometry kb_state)
endif()

# --- fe (deformable insert, solver/fe.cmake, issue 7) ---
include(${CMAKE_CURRENT_SOURCE_DIR}/fe.cmake OPTIONAL)

# --- sweep (parameter studies, issue 6) ---
if(TARGET kb_geometry)
add_library(kb_sweep STATIC kb_sweep.c)
target_include_directories(kb_sweep PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kb_sweep PUBLIC kb_core kb_study kb_geometry PRIVATE PkgConfig::CYAML PkgConfig::YAML ${KB_LIBM})
endif()
# MPI is optional: when found, consumers of kb_sweep (cmd_sweep.c) are built
# with KB_HAVE_MPI and linked to MPI (mpirun -n R kneebench sweep ...).
# FindMPI fails hard when mpicc exists without its headers (openmpi-bin
# without libopenmpi-dev), so look for mpi.h first.
find_program(KB_MPICC mpicc)
set(KB_MPI_HEADER_DIRS /usr/include /usr/lib/x86_64-linux-gnu/openmpi/include)
if(KB_MPICC)
  execute_process(COMMAND ${KB_MPICC} --showme:incdirs OUTPUT_VARIABLE KB_MPI_INC
                  ERROR_QUIET OUTPUT_STRIP_TRAILING_WHITESPACE)
  separate_arguments(KB_MPI_INC)
  list(APPEND KB_MPI_HEADER_DIRS ${KB_MPI_INC})
endif()
find_path(KB_MPI_H_DIR mpi.h PATHS ${KB_MPI_HEADER_DIRS} NO_DEFAULT_PATH)
if(KB_MPICC AND KB_MPI_H_DIR)
  find_package(MPI COMPONENTS C QUIET)
endif()
if(MPI_C_FOUND AND TARGET kb_sweep)
  target_compile_definitions(kb_sweep INTERFACE KB_HAVE_MPI)
  target_link_libraries(kb_sweep INTERFACE MPI::MPI_C)
  message(STATUS "sweep: MPI found (${MPI_C_VERSION}): kneebench sweep runs under mpirun")
else()
  message(STATUS "sweep: MPI not found (libopenmpi-dev): kneebench sweep without MPI")
endif()
