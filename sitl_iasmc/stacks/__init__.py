"""Other flight stacks flying our vehicle: our plant, rotors, disturbance and sensors as the simulator of
a real firmware (Betaflight's SITL, run here), or of PX4 and ArduPilot over their simulator interfaces."""


class StackError(RuntimeError):
    """A stack could not fly (built, configured, started, armed): one line, what and why."""
