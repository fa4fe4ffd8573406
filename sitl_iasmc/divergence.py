"""When a flight is lost: the one rule both engines apply at every control step.

A vehicle has diverged when its body rate exceeds what its gyro can measure (2000 deg/s, the range a
controller accepts from the network: samples.GYRO_RANGE_RAD_S), or when its state, its attitude estimate
or its commanded torque is no longer a finite number. Past the first, the controller is blind and the
flight is a tumble (an unstable gain set, a delay too long for its gains): its metrics are null, and a
sweep counts it instead of averaging it.
"""

from __future__ import annotations

import math

from sitl_iasmc.laws import law
from sitl_iasmc.samples import GYRO_RANGE_RAD_S


@law
def lost(rates: tuple[float, float, float], estimate: tuple[float, ...], torque: tuple[float, float, float]) -> bool:
    for v in rates:
        if not abs(v) <= GYRO_RANGE_RAD_S:  # (NaN fails too)
            return True
    for v in estimate:
        if not math.isfinite(v):
            return True
    for v in torque:
        if not math.isfinite(v):
            return True
    return False
