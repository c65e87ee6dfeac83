name: bad-missing
design:
  from: nosuch.yaml
