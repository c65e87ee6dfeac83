name: bad-no-block
design:
  name: mine
  from: no-block.yaml
