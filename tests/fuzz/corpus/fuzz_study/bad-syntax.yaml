name: "unterminated
materials:
  friction: 0.1
