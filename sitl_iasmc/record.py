"""The flight record: one row per control step, what metrics and figures are computed from.

Row k holds the samples at t_k, the controller's answer to them, and the wrench the rotors actually
applied over [t_k, t_k + dt] (the delayed, clipped command). Saved as a compressed .npz.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

# name -> columns; a row is the concatenation of these, in this order.
COLUMNS: dict[str, int] = {
    "t_s": 1,
    "eta_d": 3,  # desired Euler angles (rad)
    "eta_true": 3,
    "eta_fb": 3,  # the attitude the controller fed back (EKF or truth)
    "eta_ekf": 3,
    "eta_gyro": 3,
    "bias_ekf": 3,
    "bias_true": 3,
    "rate_d": 3,  # body-rate setpoint w_d (rad/s)
    "rate_true": 3,
    "rate_meas": 3,  # raw gyro as received
    "torque_cmd": 3,  # N m, after the controller's limits
    "torque_applied": 3,  # N m, from the clipped rotor speeds (without the disturbance)
    "thrust_applied": 1,
    "sliding": 3,
    "gain": 3,
    "saturated": 3,
}


@dataclass
class FlightRecord:
    scenario: str
    controller: str
    seed: int
    mode: str
    control_dt_s: float
    duration_s: float
    torque_limit_nm: tuple[float, float, float]
    data: dict[str, np.ndarray] = field(default_factory=dict)

    @classmethod
    def from_rows(cls, rows: list[tuple[float, ...]], **meta: Any) -> "FlightRecord":
        table = np.asarray(rows, dtype=float).reshape(len(rows), sum(COLUMNS.values()))
        data, i = {}, 0
        for name, width in COLUMNS.items():
            col = table[:, i : i + width]
            data[name] = col[:, 0] if width == 1 else col
            i += width
        return cls(data=data, **meta)

    def __getattr__(self, name: str) -> np.ndarray:
        data = self.__dict__.get("data", {})
        if name in data:
            return data[name]
        raise AttributeError(name)

    def save(self, path: str | Path) -> None:
        meta = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "data"}
        np.savez_compressed(path, __meta__=np.array(repr(meta)), **self.data)

    @classmethod
    def load(cls, path: str | Path) -> "FlightRecord":
        import ast

        with np.load(path) as npz:
            meta = ast.literal_eval(str(npz["__meta__"]))
            data = {k: npz[k] for k in npz.files if k != "__meta__"}
        return cls(data=data, **meta)
