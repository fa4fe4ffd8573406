"""What each process records and sends every control step, defined once per side.

A layout is a table of signals: name (the flight record's column), unit, width, and how to read the
value from what that process holds at the end of a control step. The controller holds its
`ControlStatus` and the step's turnaround; the vehicle holds the `TruthState` it sensed, the gyro bias
in that sample and the wrench (U1..U4) its rotors applied over the step. From the table come:

- `record_columns` and `record_row(...)`: the flight record (record.py, sim.py, both processes); the
  row takes the sources its recorded signals read: `CONTROLLER.record_row(status)`,
  `VEHICLE.record_row(truth, bias_true, wrench)`;
- `telemetry(*sources)`: the DEBUG_FLOAT_ARRAY `time_usec` and `data` (link/telemetry.py), e.g.
  `CONTROLLER.telemetry(status, turnaround_us)`;
- `row_from_telemetry(time_usec, data)`: the record row a received array carries (`report`).

The table's order is the wire order of DEBUG_FLOAT_ARRAY.data, which the README documents and ground
stations and scripts index by: add a signal at the end, never reorder. Pure: no I/O, no MAVLink.
"""

from __future__ import annotations

import ast
from collections.abc import Callable
from dataclasses import dataclass, field

DEBUG_FLOAT_ARRAY_LEN = 58  # MAVLink's DEBUG_FLOAT_ARRAY.data


@dataclass(frozen=True)
class Signal:
    name: str  # the record's column; the telemetry's slot
    unit: str
    width: int
    read: str  # a Python expression over the layout's sources
    recorded: bool = True  # False: telemetry only (a property of the process, not of the flight)


@dataclass(frozen=True)
class Layout:
    """One side's table; the builders are generated from it (once, as `dataclasses` generates
    `__init__`): one tuple expression a step, not a Python call per signal, on the hot path."""

    name: str  # DEBUG_FLOAT_ARRAY.name
    array_id: int  # DEBUG_FLOAT_ARRAY.array_id
    sources: tuple[str, ...]  # the builders' arguments, what `read` and `time_usec` may use
    time_usec: str  # the control step's sample time: the record's t_s, the array's time_usec
    signals: tuple[Signal, ...]
    # generated from the above:
    record_columns: dict[str, int] = field(init=False, repr=False, compare=False)  # name -> width, t_s first
    offsets: dict[str, slice] = field(init=False, repr=False, compare=False)  # name -> its slots in data
    record_row: Callable[..., tuple] = field(init=False, repr=False, compare=False)  # (*used sources) -> row
    telemetry: Callable[..., tuple] = field(init=False, repr=False, compare=False)  # (*sources) -> (t, data)
    row_from_telemetry: Callable[..., tuple] = field(init=False, repr=False, compare=False)  # (t, data) -> row

    def __post_init__(self) -> None:
        names = [s.name for s in self.signals]
        if len(set(names)) != len(names) or "t_s" in names:
            raise ValueError(f"layout {self.name}: signal names must be unique and not t_s (got {names})")
        width = sum(s.width for s in self.signals)
        if width > DEBUG_FLOAT_ARRAY_LEN:
            raise ValueError(
                f"layout {self.name}: {width} values do not fit DEBUG_FLOAT_ARRAY's {DEBUG_FLOAT_ARRAY_LEN}"
            )
        offsets, i = {}, 0
        for s in self.signals:
            offsets[s.name] = slice(i, i + s.width)
            i += s.width
        recorded = [s for s in self.signals if s.recorded]
        # the record row takes only the sources its signals read (the controller's: the status alone)
        used = set().union(*(_names(e) for e in [self.time_usec, *(s.read for s in recorded)]))
        record_args = ", ".join(a for a in self.sources if a in used)
        wire_args = ", ".join(self.sources)
        slots = [(_slot(offsets[s.name]), s.width) for s in recorded]
        code = {
            "record_row": f"lambda {record_args}: ({self.time_usec} * 1e-6, {_values((s.read, s.width) for s in recorded)})",
            "telemetry": f"lambda {wire_args}: ({self.time_usec}, [{_values((s.read, s.width) for s in self.signals)}*_PAD])",
            "row_from_telemetry": f"lambda time_usec, data: (time_usec * 1e-6, {_values(slots)})",
        }
        namespace = {"_PAD": (0.0,) * (DEBUG_FLOAT_ARRAY_LEN - width)}
        for attr, src in code.items():
            fn = eval(compile(src, f"<layout {self.name}.{attr}>", "eval"), namespace)
            fn.__doc__ = src
            object.__setattr__(self, attr, fn)
        object.__setattr__(self, "record_columns", {"t_s": 1, **{s.name: s.width for s in recorded}})
        object.__setattr__(self, "offsets", offsets)

    @property
    def record_width(self) -> int:
        return sum(self.record_columns.values())

    def describe(self) -> str:
        """The wire layout, one `[a:b] name (unit)` a signal: what the README table says."""
        return "  ".join(
            f"[{o.start}{'' if s.width == 1 else f':{o.stop}'}] {s.name} ({s.unit})"
            for s, o in zip(self.signals, self.offsets.values())
        )


def _names(expr: str) -> set[str]:
    return {n.id for n in ast.walk(ast.parse(expr, mode="eval")) if isinstance(n, ast.Name)}


def _slot(o: slice) -> str:
    return f"data[{o.start}]" if o.stop - o.start == 1 else f"data[{o.start}:{o.stop}]"


def _values(exprs_widths) -> str:
    """The items of a tuple display: `e, ` for a scalar, `*e, ` for a vector."""
    return "".join(f"{e}, " if w == 1 else f"*{e}, " for e, w in exprs_widths)


# Controller: what it estimated, commanded and kept inside, every control step.
CONTROLLER = Layout(
    "IASMC",
    1,
    ("status", "turnaround_us"),
    "status.time_usec",
    (
        Signal("sliding", "rad/s", 3, "status.rate.sliding"),  # s; the rate error for PID
        Signal("gain", "k_unit", 3, "status.rate.gain"),  # k; fixed k_max for SMC, zeros for PID
        Signal("torque_cmd", "N m", 3, "status.rate.torque_cmd_nm"),  # after the controller's limits
        Signal("rate_d", "rad/s", 3, "status.rate_sp"),  # body-rate setpoint w_d
        Signal("eta_ekf", "rad", 3, "status.euler_ekf"),
        Signal("bias_ekf", "rad/s", 3, "status.bias_ekf"),
        Signal("turnaround_us", "us", 1, "turnaround_us", recorded=False),  # sample in -> command out
        Signal("eta_d", "rad", 3, "status.setpoint.eta"),  # desired Euler angles
        Signal("eta_fb", "rad", 3, "status.euler_est"),  # the attitude fed back (EKF or truth)
        Signal("eta_gyro", "rad", 3, "status.euler_gyro_only"),
        Signal("rate_meas", "rad/s", 3, "status.gyro_raw"),  # the gyro sample as received
        Signal("saturated", "0/1", 3, "status.rate.saturated"),  # torque at its limit, per axis
    ),
)

# Vehicle: the truth and what its rotors applied (the delayed, clipped command) over the step.
VEHICLE = Layout(
    "VEHICLE",
    2,
    ("truth", "bias_true", "wrench"),
    "truth.time_usec",
    (
        Signal("torque_applied", "N m", 3, "wrench[1:4]"),  # U2..U4 (without the disturbance)
        Signal("thrust_applied", "N", 1, "wrench[0]"),  # U1
        Signal("bias_true", "rad/s", 3, "bias_true"),  # gyro bias + drift in the sample
        Signal("eta_true", "rad", 3, "truth.euler_rad"),
        Signal("rate_true", "rad/s", 3, "truth.rates_rad_s"),
    ),
)
