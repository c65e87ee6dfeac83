materials:
  friction: nan
