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

__all__ = ["Flight", "FlightResult", "fly"]


def __getattr__(name: str):
    # on first use: importing the engine imports numba (0.3 s), which `sim --engine scalar` and anything
    # that only asks fleet.cache whether a kernel is compiled do not need
    if name in __all__:
        from sitl_iasmc.fleet import engine

        return getattr(engine, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
