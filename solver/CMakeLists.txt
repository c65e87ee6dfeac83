# solver/: the model. Each module is its own static library so that a test
# links only what it exercises. Sources are listed explicitly.

# --- study (study files, libcyaml) ---

# --- loads (load cycles: readers and the synthetic stand-in) ---

# --- geometry (parametric implant, meshes, distance queries) ---

# --- model (rigid-body equilibrium solver) ---
