"""Controllers, all pure: outer attitude PD, inner IASMC / classical SMC / PX4-style PID rate loops."""
