"""The flight record: one row per control step, what metrics and figures are computed from.

Row k holds the samples at t_k, the controller's answer to them, and the wrench the rotors actually
applied over [t_k, t_k + dt] (the delayed, clipped command). Saved as a compressed .npz.
"""

from __future__ import annotations

from array import array
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from sitl_iasmc import layout

# What each side knows, name -> width, from the one table per side (layout.py). The vehicle knows the
# truth and what its rotors applied; the controller knows its estimates, setpoints and internals. A row
# of each is written per control step: `layout.VEHICLE.record_row(truth, bias_true, wrench)` and
# `layout.CONTROLLER.record_row(status)`.
VEHICLE_COLUMNS: dict[str, int] = layout.VEHICLE.record_columns
CONTROLLER_COLUMNS: dict[str, int] = layout.CONTROLLER.record_columns


class RowStore:
    """Rows of floats for a long flight, 8 bytes a value (a list of tuples costs ~5x that): the
    processes record every step for as long as they fly."""

    def __init__(self, width: int):
        self.width = width
        self._data = array("d")

    def append(self, row) -> None:
        self._data.extend(row)

    def clear(self) -> None:
        self._data = array("d")

    def __len__(self) -> int:
        return len(self._data) // self.width

    def table(self) -> np.ndarray:
        return np.frombuffer(self._data, dtype=float).reshape(len(self), self.width).copy()


def columns(rows, widths: dict[str, int]) -> dict[str, np.ndarray]:
    """Named columns from a list of rows or a RowStore."""
    table = (
        rows.table()
        if isinstance(rows, RowStore)
        else np.asarray(rows, dtype=float).reshape(len(rows), sum(widths.values()))
    )
    data, i = {}, 0
    for name, width in widths.items():
        col = table[:, i : i + width]
        data[name] = col[:, 0] if width == 1 else col
        i += width
    return data


@dataclass
class FlightRecord:
    scenario: str
    controller: str
    seed: int
    mode: str
    control_dt_s: float
    duration_s: float
    data: dict[str, np.ndarray] = field(default_factory=dict)

    @classmethod
    def from_parts(
        cls, vehicle_data: dict[str, np.ndarray], controller_data: dict[str, np.ndarray], **meta: Any
    ) -> FlightRecord:
        """Join the two sides' columns on the vehicle's control steps.

        Lockstep and in-process, the controller answered every step: its rows are the vehicle's, one for
        one. In real time over a lossy link some samples never reached it; at those steps the rotors held
        its previous command, and so does the record (its previous row). Steps after the controller's
        last row are dropped (the vehicle flew on alone: a failsafe, or the end)."""
        vt, ct = vehicle_data["t_s"], controller_data["t_s"]
        if len(ct) == 0:
            raise ValueError("the controller recorded no control steps")
        n = int(np.searchsorted(vt, ct[-1], side="right"))
        idx = np.clip(np.searchsorted(ct, vt[:n], side="right") - 1, 0, None)
        if not np.isin(ct[ct <= vt[n - 1]], vt).all():  # (it may have answered a last sample never flown)
            raise ValueError("vehicle and controller records do not share their control steps")
        ctl = {k: v[idx] for k, v in controller_data.items()}
        data = {**ctl, **{k: v[:n] for k, v in vehicle_data.items()}}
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
    def load(cls, path: str | Path) -> FlightRecord:
        import ast

        with np.load(path) as npz:
            meta = ast.literal_eval(str(npz["__meta__"]))
            data = {k: npz[k] for k in npz.files if k != "__meta__"}
        return cls(data=data, **meta)
