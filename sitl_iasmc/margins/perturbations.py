"""What `sitl-iasmc margins` perturbs, and when a controller keeps control. Pure: parameters in, `--set`
items and verdicts out (no I/O, no clock, no dask).

Each perturbation changes one plant-side key (`truth.*`: the vehicle flies it, the controller keeps its
nominal value), one at a time, the rest nominal:

| name           | key (truth.)                    | value                                | grid            | cap        |
|----------------|---------------------------------|--------------------------------------|-----------------|------------|
| delay          | actuator.delay_s                | the delay (s), up from the nominal   | 0.5 ms or dt    | 100 ms     |
| motor_tau      | rotor.motor_time_constant_s     | the time constant (s), up            | 1 ms            | 100 ms     |
| inertia_rp_up  | airframe.inertia_kg_m2          | scale on roll and pitch, up from 1   | 0.02            | 5          |
| inertia_rp_down| airframe.inertia_kg_m2          | scale on roll and pitch, down from 1 | 0.02            | 0.2        |
| inertia_y_up   | airframe.inertia_kg_m2          | scale on yaw, up from 1              | 0.02            | 5          |
| inertia_y_down | airframe.inertia_kg_m2          | scale on yaw, down from 1            | 0.02            | 0.2        |
| gyro_bias      | sensors.gyro_bias_rad_s         | bias added on all three axes (rad/s) | 1e-4            | 0.05 rad/s |

The grid is never finer than the engine resolves (`Perturbation.at`): a command acts at the first physics
substep at or after its delay, so the delay's grid is max(0.5 ms, scenario.physics_dt_s) (finer steps
would fly identically); the motor lag, the inertia and the bias act continuously.

The gyro bias margin measures the estimator as much as the controller: the EKF estimates the bias (from a
prior the gyro calibration sets, `ekf.gyro_calibration_s`) and every controller shares that estimator, so
what differs between controllers is how they ride out the estimate's transient, not how they reject a
bias.

The nominal is the scenario's plant: its [truth] value where the scenario or `--set truth.K=V` sets one,
else the section's; a scenario's [uncertainty] set is switched off (margins.runner), so nothing is drawn.
A controller keeps control at a value when none of its seeds' flights lost control
(`flight.lost_control`) or diverged, and the mean over the seeds of `angles.rmse_after_2s_deg` is within
`bound` times its nominal mean on every axis. What ends a margin (`failure`) is "lost_control" (some seed
lost control or diverged at the next grid value) or "rmse_bound" (none did, but the mean RMSE passed the
bound on some axis); a margin never ended is limited by the "cap".
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from sitl_iasmc.params import Params

AXES = ("roll", "pitch", "yaw")
RMSE = "angles.rmse_after_2s_deg"
LOST, DIVERGED = "flight.lost_control", "flight.diverged"
LOST_CONTROL, RMSE_BOUND, CAP = "lost_control", "rmse_bound", "cap"  # what limits a margin


@dataclass(frozen=True)
class Perturbation:
    name: str
    label: str  # for figures
    column: str  # for tables
    key: str  # the plant-side key, without truth.
    kind: str  # "absolute": the key's value; "scale": its nominal times the value on `axes`; "offset": added
    cap: float
    resolution: float
    unit: str  # of the value, SI ("s", "rad/s", "x" for a scale)
    shown_unit: str  # as tables show it
    shown_factor: float  # value * shown_factor in shown_unit
    axes: tuple[int, ...] = (0, 1, 2)
    # a step (a `section.key` of the parameters) the engine resolves the value at: the grid is never finer
    resolved_by: str | None = None

    @property
    def direction(self) -> int:
        """+1: searched up from the nominal; -1: down (a scale whose cap is below 1)."""
        return -1 if self.kind == "scale" and self.cap < 1 else 1

    def at(self, params: Params) -> Perturbation:
        """This perturbation on `params`' engine: its grid max(resolution, the step the engine resolves the
        value at), so no two grid values fly the same (the delay: at physics substeps)."""
        if self.resolved_by is None:
            return self
        step = float(params.value(self.resolved_by))
        return self if step <= self.resolution else dataclasses.replace(self, resolution=step)

    def nominal(self, params: Params) -> float:
        """The value at the nominal plant: the key's for "absolute", 1 for a scale, 0 for an offset."""
        if self.kind == "absolute":
            return float(params.value(f"truth.{self.key}"))
        return 1.0 if self.kind == "scale" else 0.0

    def item(self, params: Params, value: float) -> str:
        """The `--set` item that flies `value` (on top of the nominal's)."""
        if self.kind == "absolute":
            return f"truth.{self.key}={_num(value)}"
        v = tuple(float(x) for x in params.value(f"truth.{self.key}"))
        out = [(x * value if self.kind == "scale" else x + value) if i in self.axes else x for i, x in enumerate(v)]
        return f"truth.{self.key}=[{', '.join(_num(x) for x in out)}]"

    def shown(self, value: float) -> str:
        digits = max(0, -math.floor(math.log10(self.resolution * self.shown_factor) + 1e-9))
        return f"{value * self.shown_factor:.{digits}f}"

    def describe(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "key": f"truth.{self.key}",
            "kind": self.kind,
            "axes": [AXES[i] for i in self.axes] if self.kind != "absolute" else None,
            "direction": "up" if self.direction > 0 else "down",
            "cap": self.cap,
            "resolution": self.resolution,
            "resolved_by": self.resolved_by,
            "unit": self.unit,
        }


def _num(x: float) -> str:
    return repr(round(float(x), 12))


J = "airframe.inertia_kg_m2"
PERTURBATIONS = (
    Perturbation("delay", "actuator delay", "delay", "actuator.delay_s", "absolute", 0.100, 0.0005, "s", "ms", 1e3,
                 resolved_by="scenario.physics_dt_s"),  # a command acts at the first physics substep after its delay
    Perturbation("motor_tau", "motor time constant", "motor tau", "rotor.motor_time_constant_s", "absolute", 0.100, 0.001, "s", "ms", 1e3),
    Perturbation("inertia_rp_up", "inertia roll+pitch, up", "J r+p up", J, "scale", 5.0, 0.02, "x", "x", 1.0, (0, 1)),
    Perturbation("inertia_rp_down", "inertia roll+pitch, down", "J r+p down", J, "scale", 0.2, 0.02, "x", "x", 1.0, (0, 1)),
    Perturbation("inertia_y_up", "inertia yaw, up", "J yaw up", J, "scale", 5.0, 0.02, "x", "x", 1.0, (2,)),
    Perturbation("inertia_y_down", "inertia yaw, down", "J yaw down", J, "scale", 0.2, 0.02, "x", "x", 1.0, (2,)),
    Perturbation("gyro_bias", "gyro bias, all axes", "gyro bias", "sensors.gyro_bias_rad_s", "offset", 0.05, 1e-4, "rad/s", "rad/s", 1.0),
)  # fmt: skip
BY_NAME = {p.name: p for p in PERTURBATIONS}


@dataclass(frozen=True)
class Stats:
    """A value's flights (one per seed), summed up."""

    flights: int
    lost: int  # lost control or diverged
    diverged: int
    rmse_deg: tuple[float, float, float]  # mean over the flights that have it (nan if none)

    @property
    def worst_rmse_deg(self) -> float:
        finite = [x for x in self.rmse_deg if math.isfinite(x)]
        return max(finite) if len(finite) == 3 else math.nan

    def describe(self) -> dict[str, Any]:
        return {
            "rmse_deg": {a: _json_float(x) for a, x in zip(AXES, self.rmse_deg)},
            "lost_control": self.lost,
            "diverged": self.diverged,
            "flights": self.flights,
        }


def _json_float(x: float) -> float | None:
    return x if math.isfinite(x) else None


def stats(rows: Iterable[dict[str, Any]]) -> Stats:
    """Stats of flattened metric rows (sweep/task.flatten): a diverged flight has lost control too, and a
    missing `flight.lost_control` reads as False."""
    rows = list(rows)
    diverged = sum(bool(r.get(DIVERGED)) for r in rows)
    lost = sum(bool(r.get(DIVERGED)) or bool(r.get(LOST)) for r in rows)
    means = []
    for a in AXES:
        v = [float(r[f"{RMSE}.{a}"]) for r in rows if r.get(f"{RMSE}.{a}") is not None]
        v = [x for x in v if math.isfinite(x)]
        means.append(sum(v) / len(v) if v else math.nan)
    return Stats(len(rows), lost, diverged, (means[0], means[1], means[2]))


def over_bound(at: Stats, nominal: Stats, bound: float) -> tuple[str, ...]:
    """The axes whose mean RMSE is beyond bound x the nominal's (or has none)."""
    return tuple(a for a, x, n in zip(AXES, at.rmse_deg, nominal.rmse_deg) if not (math.isfinite(x) and x <= bound * n))


def failure(at: Stats, nominal: Stats, bound: float) -> str | None:
    """Why a value does not keep control: LOST_CONTROL (a flight lost control or diverged, or none flew),
    RMSE_BOUND (the mean RMSE beyond bound x the nominal's on some axis); None if it keeps control."""
    if at.lost or at.flights == 0:
        return LOST_CONTROL
    return RMSE_BOUND if over_bound(at, nominal, bound) else None


def keeps_control(at: Stats, nominal: Stats, bound: float) -> bool:
    """No flight lost control, and the mean RMSE within bound x the nominal's on every axis."""
    return failure(at, nominal, bound) is None
