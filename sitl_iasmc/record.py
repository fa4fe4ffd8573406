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
SPOOL_BUFFER_BYTES = 4 << 20  # what one RecordWriter holds before it appends to its scratch files
FLEET_BUFFER_BYTES = 64 << 20  # what RecordWriters hold in all before they append to their scratch files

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
    """A flight record written as it flies, in flat memory: chunks of columns (`add`) gather in a buffer of
    `buffer_bytes`, which is appended to a scratch file per column in a folder beside `path` when full (no
    file stays open between: a fleet writes a thousand records at once); `close(meta)` then writes the
    .npz that FlightRecord.save writes (loaded alike by FlightRecord.load), copying those files into it a
    block at a time, and removes the folder. `abort()` (or an error in close) leaves neither behind: half
    a record is not one."""

    def __init__(self, path: str | Path, buffer_bytes: int | None = SPOOL_BUFFER_BYTES):
        self.path = Path(path)
        self.spool = self.path.with_name(f".{self.path.name}.spool")
        self.buffer_bytes = buffer_bytes
        self.shapes: dict[str, tuple[int, ...]] = {}  # per column: (rows so far, *width)
        self._pending: dict[str, list[np.ndarray]] = {}
        self._pending_bytes = 0

    def add(self, chunk: dict[str, np.ndarray]) -> None:
        for name, values in chunk.items():
            values = np.array(values, dtype=float, order="C")  # a copy: the caller reuses its rows
            if name not in self.shapes:
                self.shapes[name] = (0, *values.shape[1:])
                self._pending[name] = []
            rows, *width = self.shapes[name]
            self.shapes[name] = (rows + len(values), *width)
            self._pending[name].append(values)
            self._pending_bytes += values.nbytes
        if self.buffer_bytes is not None and self._pending_bytes >= self.buffer_bytes:
            self.flush()

    @property
    def held(self) -> int:
        """Bytes in the buffer, not yet in the scratch files."""
        return self._pending_bytes

    def flush(self) -> None:
        if not self._pending_bytes:
            return
        self.spool.mkdir(parents=True, exist_ok=True)
        for name, parts in self._pending.items():
            if parts:
                with open(self._file(name), "ab") as f:
                    np.concatenate(parts).tofile(f)  # (one write: tofile is slow on many small arrays)
                parts.clear()
        self._pending_bytes = 0

    def close(self, meta: dict[str, Any], rows: int | None = None) -> Path:
        """The .npz, of the first `rows` rows if given (a diverged flight's record ends where it diverged)."""
        import zipfile

        part = self.path.with_name(f".{self.path.name}.part")
        try:
            self.flush()
            with zipfile.ZipFile(part, "w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as npz:
                with npz.open("__meta__.npy", "w") as member:
                    np.lib.format.write_array(member, np.array(repr(meta)))
                for name, (n, *width) in self.shapes.items():
                    shape = (n if rows is None else min(n, rows), *width)
                    left = 8 * int(np.prod(shape))
                    header = {"descr": "<f8", "fortran_order": False, "shape": shape}
                    with npz.open(f"{name}.npy", "w", force_zip64=True) as member:
                        np.lib.format.write_array_header_2_0(member, header)
                        if left:
                            with open(self._file(name), "rb") as raw:
                                while left and (block := raw.read(min(SPOOL_BLOCK_BYTES, left))):
                                    member.write(block)
                                    left -= len(block)
            os.replace(part, self.path)
        except BaseException:
            part.unlink(missing_ok=True)
            raise
        finally:
            self._remove_spool()
        return self.path

    def abort(self) -> None:
        self._remove_spool()

    def _file(self, name: str) -> Path:
        return self.spool / f"{list(self.shapes).index(name)}.f8"

    def _remove_spool(self) -> None:
        self._pending, self._pending_bytes = {}, 0
        for name in self.shapes:
            self._file(name).unlink(missing_ok=True)
        try:
            self.spool.rmdir()
        except OSError:
            pass


class RecordWriters:
    """Many flight records written as they fly (the fleet engine's record_sink, for `sim --records`), in
    memory bounded by `buffer_bytes` for all of them: when their buffers hold that much, every one is
    appended to its scratch files. `add(ns, columns)`: the chunk of flights ns, columns shaped (steps,
    len(ns), ...); `end(n, rows)`: flight n's record is its first `rows` rows, written now. Thread-safe
    (the fleet's parts fly side by side); `abort()` leaves no scratch of the records not ended."""

    def __init__(
        self, paths: dict[int, Path], metas: dict[int, dict[str, Any]], buffer_bytes: int = FLEET_BUFFER_BYTES
    ):
        import threading

        self._writers = {n: RecordWriter(path, buffer_bytes=None) for n, path in paths.items()}
        self._metas = metas
        self._lock = threading.Lock()
        self.buffer_bytes = buffer_bytes
        self._held = 0  # bytes in the writers' buffers
        self.saved: list[Path] = []

    def add(self, ns: list[int], columns: dict[str, np.ndarray]) -> None:
        with self._lock:
            for j, n in enumerate(ns):
                if (writer := self._writers.get(n)) is not None:
                    before = writer.held
                    writer.add({name: values[:, j] for name, values in columns.items()})
                    self._held += writer.held - before
            if self._held >= self.buffer_bytes:
                for writer in self._writers.values():
                    writer.flush()
                self._held = 0

    def end(self, n: int, rows: int) -> None:
        with self._lock:
            writer = self._writers.pop(n, None)
            if writer is not None:
                self._held -= writer.held
                self.saved.append(writer.close(self._metas[n], rows))

    def abort(self) -> None:
        with self._lock:
            for writer in self._writers.values():
                writer.abort()
            self._writers, self._held = {}, 0
