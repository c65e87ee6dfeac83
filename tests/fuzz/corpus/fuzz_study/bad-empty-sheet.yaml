loads:
  cycles:
    - cycle: kneebend
      sheet: ""
