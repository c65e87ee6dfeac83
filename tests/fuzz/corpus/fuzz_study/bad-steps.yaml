loads:
  steps: 5
