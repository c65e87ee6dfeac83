# state/: the per-step state file (HDF5 + XDMF + CSV) written by the solver
# and read by render/ and report/.

# Serial HDF5 C library (Debian: libhdf5-dev ships hdf5-serial.pc).
pkg_search_module(KB_HDF5 REQUIRED IMPORTED_TARGET hdf5-serial hdf5)

add_library(kb_state STATIC
  kb_state_layout.c
  kb_metrics.c
  kb_state_h5.c
  kb_state_writer.c
  kb_state_reader.c
  kb_state_csv.c
  kb_state_xdmf.c
)
target_include_directories(kb_state PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# HDF5 is public so that tests can inspect the files they write.
target_link_libraries(kb_state PUBLIC kb_core PkgConfig::KB_HDF5 ${KB_LIBM})
