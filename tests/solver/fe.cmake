# tests/solver/fe.cmake - tests of the deformable insert (solver/kb_fe.h).
if(TARGET kb_fe)
  kb_add_test(test_fe SOURCES solver/test_fe.c LIBS kb_fe kb_geometry kb_study TIMEOUT 300)
endif()
