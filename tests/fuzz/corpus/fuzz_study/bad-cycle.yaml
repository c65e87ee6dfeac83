loads:
  cycles:
    - cycle: kneebend
    - cycle: jogging
