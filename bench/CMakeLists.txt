# bench/: benchmark programs that print their figures (not part of ctest).
