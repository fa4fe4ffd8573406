"""Attitude estimation: the paper's EKF (on filterpy) and the gyro-only integrator it is compared to."""
