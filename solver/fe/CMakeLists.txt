# solver/fe: the deformable (finite-element) insert, kb_fe. SuiteSparse 5.12 ships no pkg-config or CMake files
# so its headers and libraries are found by name.
# BLAS/LAPACK: the Debian alternatives (libblas.so/liblapack.so) point at
# OpenBLAS when libopenblas0-pthread is installed.
find_path(KB_SUITESPARSE_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
foreach(lib cholmod umfpack amd colamd camd ccolamd suitesparseconfig)
  string(TOUPPER ${lib} LIBU)
  find_library(KB_${LIBU}_LIBRARY ${lib} REQUIRED)
endforeach()
find_library(KB_METIS_LIBRARY NAMES metis libmetis.so.5)
find_library(KB_LAPACK_LIBRARY NAMES lapack REQUIRED)
find_library(KB_BLAS_LIBRARY NAMES openblas blas REQUIRED)

add_library(kb_fe STATIC
  kb_fe.c
  kb_fe_hertz.c
  kb_fe_mesh.c
  kb_fe_element.c
  kb_fe_contact.c
  kb_fe_linear.c
  kb_fe_solve.c
  kb_fe_full.c
)
target_include_directories(kb_fe PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${KB_SUITESPARSE_INCLUDE_DIR})
target_link_libraries(kb_fe PUBLIC kb_geometry kb_core
  ${KB_CHOLMOD_LIBRARY} ${KB_UMFPACK_LIBRARY} ${KB_AMD_LIBRARY} ${KB_COLAMD_LIBRARY}
  ${KB_CAMD_LIBRARY} ${KB_CCOLAMD_LIBRARY} ${KB_SUITESPARSECONFIG_LIBRARY}
  ${KB_LAPACK_LIBRARY} ${KB_BLAS_LIBRARY} ${KB_LIBM})
if(KB_METIS_LIBRARY)
  target_link_libraries(kb_fe PUBLIC ${KB_METIS_LIBRARY})
endif()
