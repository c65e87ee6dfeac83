design:
  from: bad-self.yaml
  name: self
