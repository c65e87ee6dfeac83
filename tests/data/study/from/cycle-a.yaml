design:
  from: cycle-b.yaml
