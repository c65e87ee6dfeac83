# solver/: the model. Each module is its own static library so that a test
# links only what it exercises. Sources are listed explicitly.

# --- study (study files, libcyaml) ---
add_library(kb_study STATIC
  kb_study_defaults.c
)
target_include_directories(kb_study PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kb_study PUBLIC kb_core)

# --- loads (load cycles: readers and the synthetic stand-in) ---

# --- geometry (parametric implant, meshes, distance queries) ---

# --- model (rigid-body equilibrium solver) ---
