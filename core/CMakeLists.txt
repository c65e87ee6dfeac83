add_library(kb_core STATIC
  kb_csv.c
  kb_error.c
  kb_log.c
  kb_util.c
)
target_include_directories(kb_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(kb_core PRIVATE
  KB_VERSION="${PROJECT_VERSION}" KB_GIT_REVISION="${KB_GIT_REVISION}")
target_link_libraries(kb_core PUBLIC ${KB_LIBM})
