# solver/verify: the verification table (`kneebench verify`).
add_library(kb_verify STATIC
  kb_verify.c
)
target_include_directories(kb_verify PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kb_verify PUBLIC kb_model kb_fe kb_geometry kb_loads kb_study kb_core)
