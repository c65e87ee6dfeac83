name: x
material:
  friction: 0.1
