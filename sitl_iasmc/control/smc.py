"""Classical sliding mode control, the paper's baseline: the IASMC's surface and equivalent control
with a fixed gain k_max and the sign function instead of k(t) sat(s/phi). It switches the full
J k_max every step the sign of s flips, which is the chattering the paper sets out to remove.
"""

from __future__ import annotations

from sitl_iasmc.control.iasmc import IASMC


class ClassicalSMC(IASMC):
    def reset(self) -> None:
        super().reset()
        self.k = list(self.params.k_max)

    def switching(self, i: int, s: float) -> float:
        return self.k[i] * (1.0 if s > 0.0 else -1.0 if s < 0.0 else 0.0)

    def adapt(self, i: int, s: float, dt: float) -> None:
        """Fixed gain: nothing adapts."""
