"""The flight record: one row per control step, what metrics and figures are computed from.

Row k holds the samples at t_k, the controller's answer to them, and the wrench the rotors actually
applied over [t_k, t_k + dt] (the delayed, clipped command). Saved as a compressed .npz.
"""

from __future__ import annotations

import os
from array import array
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from sitl_iasmc import layout

SPOOL_BLOCK_BYTES = 1 << 20  # what RecordWriter copies into the .npz at a time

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

    @classmethod
    def from_chunks(cls, chunks: list[dict[str, np.ndarray]], *meta: Any) -> FlightRecord:
        """The record of the chunks a flight handed on in order (sitl_iasmc.sim.fly); meta in field order."""
        return cls(*meta, {k: np.concatenate([c[k] for c in chunks]) for k in chunks[0]})

    def meta(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "data"}

    def save(self, path: str | Path) -> None:
        np.savez_compressed(path, __meta__=np.array(repr(self.meta())), **self.data)

    @classmethod
    def load(cls, path: str | Path) -> FlightRecord:
        import ast

        with np.load(path) as npz:
            meta = ast.literal_eval(str(npz["__meta__"]))
            data = {k: npz[k] for k in npz.files if k != "__meta__"}
        return cls(data=data, **meta)


class RecordWriter:
    """A flight record written as it flies, in flat memory: each chunk of columns (`add`) is appended to a
    scratch file per column in a folder beside `path`; `close(meta)` then writes the .npz that
    FlightRecord.save writes (loaded alike by FlightRecord.load), copying those files into it a block at
    a time, and removes the folder. `abort()` (or an error in close) leaves neither behind: half a record
    is not one."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.spool = self.path.with_name(f".{self.path.name}.spool")
        self.spool.mkdir(parents=True, exist_ok=True)
        self.shapes: dict[str, tuple[int, ...]] = {}  # per column: (rows so far, *width)
        self._files: dict[str, Any] = {}

    def add(self, chunk: dict[str, np.ndarray]) -> None:
        for name, values in chunk.items():
            values = np.ascontiguousarray(values, dtype=float)
            if name not in self._files:
                self._files[name] = open(self.spool / f"{len(self._files)}.f8", "wb")  # noqa: SIM115 - closed in close/abort
                self.shapes[name] = (0, *values.shape[1:])
            rows, *width = self.shapes[name]
            values.tofile(self._files[name])
            self.shapes[name] = (rows + len(values), *width)

    def close(self, meta: dict[str, Any]) -> Path:
        import zipfile

        for f in self._files.values():
            f.close()
        part = self.path.with_name(f".{self.path.name}.part")
        try:
            with zipfile.ZipFile(part, "w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as npz:
                with npz.open("__meta__.npy", "w") as member:
                    np.lib.format.write_array(member, np.array(repr(meta)))
                for name, f in self._files.items():
                    header = {"descr": "<f8", "fortran_order": False, "shape": self.shapes[name]}
                    with npz.open(f"{name}.npy", "w", force_zip64=True) as member, open(f.name, "rb") as raw:
                        np.lib.format.write_array_header_2_0(member, header)
                        while block := raw.read(SPOOL_BLOCK_BYTES):
                            member.write(block)
            os.replace(part, self.path)
        except BaseException:
            part.unlink(missing_ok=True)
            raise
        finally:
            self._remove_spool()
        return self.path

    def abort(self) -> None:
        for f in self._files.values():
            f.close()
        self._remove_spool()

    def _remove_spool(self) -> None:
        for f in self._files.values():
            Path(f.name).unlink(missing_ok=True)
        self._files = {}
        try:
            self.spool.rmdir()
        except OSError:
            pass
