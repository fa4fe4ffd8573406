"""The simulated quadrotor: plant, rotors, disturbances and sensors (pure), and its autopilot face."""
