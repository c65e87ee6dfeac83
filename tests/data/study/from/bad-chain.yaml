design:
  from: sub/good.yaml
