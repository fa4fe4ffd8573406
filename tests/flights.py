"""In-process flights that several test modules fly alike (the paper's 12 s flight per controller and
seed, its 6 s baseline, paper-ekf): each is flown once per pytest run and shared.

A shared record is read-only (its arrays refuse writes), so no test can change what another one sees;
metrics are computed by each caller from it (a fresh dict each time, free to mutate). A test that checks
that flying again gives the same numbers flies again itself (`sitl_iasmc.sim.simulate`)."""

from functools import cache

from sitl_iasmc.params import load_params
from sitl_iasmc.record import FlightRecord
from sitl_iasmc.sim import simulate


@cache
def flown(
    controller: str = "iasmc", seed: int = 1, scenario: str = "paper-attitude", overrides: tuple[str, ...] = ()
) -> tuple[FlightRecord, float]:
    """(record, wall time in s) of one in-process flight, as `simulate` returns them; flown on first use."""
    p = load_params(scenario, overrides=list(overrides), seed=seed)
    record, wall_s = simulate(p, controller, seed)
    for column in record.data.values():
        column.flags.writeable = False
    return record, wall_s
