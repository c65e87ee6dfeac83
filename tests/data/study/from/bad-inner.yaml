design:
  from: bad-ref.yaml
