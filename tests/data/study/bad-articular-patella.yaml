design:
  patella:
    articular_only: true
