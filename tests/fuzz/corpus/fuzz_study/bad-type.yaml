materials:
  friction: abc
