materials: 3
