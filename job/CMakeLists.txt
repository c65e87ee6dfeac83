# job/: work above the stages that the command line only calls.
#   kb_sweep  the `sweep:` section of a study file and its members (kb_sweep.h)
#   kb_job    the jobs (kb_job.h): the sweep engine (member files, resume,
#             summary, MPI, study report) and the default job's solves, both
#             through one fork pool (kb_pool.h)
pkg_check_modules(CYAML REQUIRED IMPORTED_TARGET libcyaml)
pkg_check_modules(YAML REQUIRED IMPORTED_TARGET yaml-0.1)
add_library(kb_sweep STATIC kb_sweep.c)
target_include_directories(kb_sweep PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kb_sweep PUBLIC kb_core kb_study kb_geometry PRIVATE PkgConfig::CYAML PkgConfig::YAML ${KB_LIBM})

add_library(kb_job STATIC kb_pool.c kb_job_sweep.c kb_job_default.c)
target_include_directories(kb_job PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kb_job PUBLIC kb_core kb_study kb_sweep kb_model kb_verify kb_report kb_render
                      PRIVATE kb_geometry kb_state ${KB_LIBM})

# MPI is optional: when found, the sweep engine (kb_job_sweep.c) is built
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
if(MPI_C_FOUND)
  target_compile_definitions(kb_job PRIVATE KB_HAVE_MPI)
  target_link_libraries(kb_job PUBLIC MPI::MPI_C)
  message(STATUS "sweep: MPI found (${MPI_C_VERSION}): kneebench sweep runs under mpirun")
else()
  message(STATUS "sweep: MPI not found (libopenmpi-dev): kneebench sweep without MPI")
endif()

# preflight: everything about a study that can be checked before work starts
add_library(kb_preflight STATIC kb_preflight.c)
target_include_directories(kb_preflight PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kb_preflight PUBLIC kb_core kb_study kb_loads kb_sweep ${KB_LIBM})
