materials:
  friction: 0.1
---
name: two
