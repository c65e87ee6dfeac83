solver:
  mode: fast
