"""The fleet engine: thousands of vehicle + controller pairs in one process, each flying exactly the
flight `sitl-iasmc sim --engine scalar` flies with the same parameters and seed.

    from sitl_iasmc.fleet import Flight, fly
    results = fly([Flight(params, "iasmc", seed) for seed in range(1, 1001)])
    results[0].run["angles"]["rmse_after_2s_deg"]

One engine, two drivers: the laws (sitl_iasmc/laws.py) are the scalar engine's own functions, compiled
by numba (fleet/jit.py) into one kernel (fleet/kernel.py) that steps N vehicles; the driver
(fleet/engine.py) groups flights by time grid, draws each vehicle's seeded noise and accumulates the
metrics chunk by chunk (sitl_iasmc/metrics.py).
"""

from sitl_iasmc.fleet.engine import Flight, FlightResult, fly

__all__ = ["Flight", "FlightResult", "fly"]
