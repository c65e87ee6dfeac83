# tests/solver/fe.cmake - tests of the deformable insert (solver/kb_fe.h).
if(TARGET kb_fe)
  kb_add_test(test_fe SOURCES solver/test_fe.c LIBS kb_fe kb_geometry kb_study TIMEOUT 300)
endif()
# the knee model's deformable mode (solver/kb_model_fe.c): coupled Jacobian,
# a deformable knee bend on a 2 mm FE mesh, rigid vs deformable
if(TARGET kb_fe AND TARGET kb_model)
  kb_add_test(test_model_fe SOURCES solver/test_model_fe.c LIBS kb_model kb_fe TIMEOUT 600)
endif()
