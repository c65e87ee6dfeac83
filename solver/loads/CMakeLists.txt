# solver/loads: load cycles (CSV, OrthoLoad AKF and xlsx readers, the synthetic stand-in).
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)
pkg_check_modules(LIBXML2 REQUIRED IMPORTED_TARGET libxml-2.0)
add_library(kb_loads STATIC
  kb_loads.c
  kb_loads_csv.c
  kb_loads_akf.c
  kb_loads_xlsx.c
  kb_loads_synth.c
  kb_loads_etibia.c
)
target_include_directories(kb_loads PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kb_loads PUBLIC kb_core kb_study PRIVATE PkgConfig::LIBZIP PkgConfig::LIBXML2)
