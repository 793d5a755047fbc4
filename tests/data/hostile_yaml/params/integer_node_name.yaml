7:
  ros__parameters: {W: 0.2}
