# tests/render/tests.cmake - tests of render/ (included from tests/CMakeLists.txt).
if(TARGET kb_cv)
  kb_add_test(test_cv SOURCES render/test_cv.c LIBS kb_cv TIMEOUT 120)
endif()
if(TARGET kb_render)
  kb_add_test(test_render SOURCES render/test_render.c LIBS kb_render kb_state
    ARGS $<TARGET_FILE:kneebench> TIMEOUT 300)
  target_include_directories(test_render PRIVATE ${CMAKE_SOURCE_DIR}/render)
endif()
