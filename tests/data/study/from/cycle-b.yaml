design:
  name: b
  from: cycle-a.yaml
