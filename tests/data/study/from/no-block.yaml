name: no-block
materials:
  friction: 0.1
