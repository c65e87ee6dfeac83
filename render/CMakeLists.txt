# render/: off-screen images and videos of a run's state (OSMesa), and the
# OpenCV shim kb_cv (the project's only C++) that report/ links as well.

# ---------------------------------------------------------------- kb_cv
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio freetype)
add_library(kb_cv STATIC
  kb_cv.cpp
  kb_cv_draw.cpp
)
target_include_directories(kb_cv PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kb_cv PUBLIC kb_core PRIVATE ${OpenCV_LIBS} Threads::Threads)
target_include_directories(kb_cv SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
# C programs link the static shim: the C++ runtime comes with it.
set_target_properties(kb_cv PROPERTIES LINKER_LANGUAGE CXX)
target_link_libraries(kb_cv INTERFACE stdc++)

# ---------------------------------------------------------------- kb_render
pkg_check_modules(KB_OSMESA REQUIRED IMPORTED_TARGET osmesa)
add_library(kb_render STATIC
  kb_render.c
  kb_render_run.c
  kb_render_mesh.c
  kb_render_scene.c
  kb_render_gl.c
  kb_render_compose.c
  kb_render_field.c
  kb_render_compare.c
  kb_render_montage.c
  kb_render_overlay.c
  kb_render_colormap.c
)
target_include_directories(kb_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kb_render PUBLIC kb_cv kb_state kb_core PRIVATE PkgConfig::KB_OSMESA
  Threads::Threads ${KB_LIBM})
