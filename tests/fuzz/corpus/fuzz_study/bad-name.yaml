name: "my study"
