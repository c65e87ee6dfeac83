name: x
materials:
  friction: -0.1
