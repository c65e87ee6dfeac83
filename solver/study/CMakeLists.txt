# solver/study: study files (libcyaml), defaults and the key table.
pkg_check_modules(CYAML REQUIRED IMPORTED_TARGET libcyaml)
pkg_check_modules(YAML REQUIRED IMPORTED_TARGET yaml-0.1)
add_library(kb_study STATIC
  kb_study_defaults.c
  kb_study.c
  kb_study_schema.c
)
target_include_directories(kb_study PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kb_study PUBLIC kb_core PRIVATE PkgConfig::CYAML PkgConfig::YAML)
