"""What an attitude estimator is: one module declaring an `Estimator` (its spec). The controller feeds
back its Euler angles and subtracts its gyro bias; `--estimator NAME` (`scenario.estimator`) picks it.

- `constants(params) -> floats`, `initial(params) -> floats`: what its laws read, and its state at the
  start of a flight (from the whole Params: the sensors' noise, the control period, its own section);
- `predict(c, s, w, gyro, dt)`: one gyro sample over dt (not called on the first sample);
- `update(c, s, w, euler)`: one attitude measurement (rad); the first one initialises it;
- `output(c, s) -> (euler, bias)`: the estimate the controller uses;
- `w` is scratch space (at most MAX_SCRATCH floats) the laws may use between calls.

Like a controller's step, these are laws both engines run (the scalar engine on lists, the fleet kernel
compiled). `scalar(params)` may give the scalar engine and the processes an object of their own instead
(predict, update, euler, bias, reset): the EKF's is filterpy's, whose arithmetic the kernel's loops
follow to 1e-12 per step. `params`: its own section (`[mahony]`), if it has one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from sitl_iasmc.control.spec import blocks

Vec3 = tuple[float, float, float]
MAX_CONSTANTS = 32
MAX_STATE = 64
MAX_SCRATCH = 288


@dataclass(frozen=True)
class Estimator:
    name: str
    state: tuple[tuple[str, int], ...]
    constants: Callable[[Any], Sequence[float]]
    initial: Callable[[Any], Sequence[float]]
    predict: Callable
    update: Callable
    output: Callable
    params: type | None = None
    section: str = ""  # its params section ("" = none; the EKF's is the base section `ekf`)
    scalar: Callable[[Any], Any] | None = None
    summary: str = ""
    source: str = field(default="", compare=False)

    @property
    def state_width(self) -> int:
        return sum(w for _, w in self.state)

    @property
    def state_blocks(self) -> dict[str, tuple[int, int]]:
        return blocks(*self.state)


class EstimatorRun:
    """An estimator's laws run in Python, with the interface of the EKF object (estimation/ekf.py)."""

    def __init__(self, spec: Estimator, params: Any):
        self.spec = spec
        self.constants = [float(v) for v in spec.constants(params)]
        self._initial = [float(v) for v in spec.initial(params)]
        self.scratch = [0.0] * MAX_SCRATCH
        self.reset()

    def reset(self, euler: Vec3 | None = None) -> None:
        self.state = list(self._initial)
        if euler is not None:
            self.update(euler)

    def predict(self, gyro: Vec3, dt: float) -> None:
        self.spec.predict(self.constants, self.state, self.scratch, gyro, dt)

    def update(self, euler: Vec3) -> None:
        self.spec.update(self.constants, self.state, self.scratch, euler)

    @property
    def euler(self) -> Vec3:
        return self.spec.output(self.constants, self.state)[0]

    @property
    def bias(self) -> Vec3:
        return self.spec.output(self.constants, self.state)[1]


def make(spec: Estimator, params: Any):
    """The estimator the scalar engine and the processes run."""
    return spec.scalar(params) if spec.scalar is not None else EstimatorRun(spec, params)
