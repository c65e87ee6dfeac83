# solver/geometry: the parametric implant, CAD meshes (assimp), landmarks and
# the distance fields the contact model queries.
pkg_check_modules(ASSIMP REQUIRED IMPORTED_TARGET assimp)
add_library(kb_geometry STATIC
  kb_geometry_parametric.c
  kb_geometry_parts.c
  kb_geometry_landmarks.c
  kb_geometry_rules.c
  kb_geometry_mesh.c
  kb_implant.c
  kb_distance.c
  kb_mesh_io.c
  kb_mesh_repair.c
  kb_mesh_distance.c
)
target_include_directories(kb_geometry PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kb_geometry PUBLIC kb_core kb_study PRIVATE PkgConfig::ASSIMP Threads::Threads ${KB_LIBM})
