"""A flight of another stack, recorded from our plant's truth, and its RUN (metrics.json), the same for
every stack: the vehicle's record columns, the scenario's reference the stack was asked to fly (eta_d),
the gyro it was sent (rate_meas) and its motor outputs (NaN where none drove the rotors)."""

from __future__ import annotations

import dataclasses
import math

from sitl_iasmc import metrics
from sitl_iasmc.layout import VEHICLE
from sitl_iasmc.params import Params
from sitl_iasmc.record import FlightRecord, RowStore, columns


class StackRecorder:
    def __init__(self, params: Params, seed: int, dt: float, name: str):
        self.params, self.seed, self.dt, self.name = params, seed, dt, name
        self.rows = RowStore(VEHICLE.record_width)
        self.extra = RowStore(3 + 3 + 4)

    def __len__(self) -> int:
        return len(self.rows)

    def add(self, truth, bias_true, wrench, eta_d, gyro, outputs) -> None:
        self.rows.append(VEHICLE.record_row(truth, bias_true, wrench))
        self.extra.append((*eta_d, *gyro, *(tuple(outputs)[:4] if outputs is not None else (math.nan,) * 4)))

    def results(self, mode: str, wall_s: float, link: dict, flight: dict) -> tuple[FlightRecord, dict]:
        """(the record, its RUN): metrics from the truth; `flight`: completed and failsafe_steps."""
        data = columns(self.rows, VEHICLE.record_columns)
        extra = self.extra.table()
        data["eta_d"], data["rate_meas"], data["motors"] = extra[:, 0:3], extra[:, 3:6], extra[:, 6:10]
        sc = self.params.scenario
        rec = FlightRecord(
            scenario=sc.name,
            controller=self.name,
            seed=self.seed,
            mode=mode,
            control_dt_s=self.dt,
            duration_s=len(self.rows) * self.dt,
            data=data,
        )
        p = dataclasses.replace(self.params, scenario=dataclasses.replace(sc, seed=self.seed))
        run = metrics.truth_metrics(data, p, mode, wall_s, link)
        run["controller"] = self.name
        lost = (
            metrics.lost_control(rec, self.params.lost_control, saturation=False)
            if len(self.rows)
            else (False, None, None)
        )
        run["flight"] = {"steps": len(self.rows), "diverged": False, **flight, **metrics.flight_keys(lost)}
        return rec, run
