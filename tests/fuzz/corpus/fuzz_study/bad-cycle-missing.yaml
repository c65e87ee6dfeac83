loads:
  cycles:
    - file: a.txt
