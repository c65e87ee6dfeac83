materials:
  friction: 0.1
  friction: 0.2
