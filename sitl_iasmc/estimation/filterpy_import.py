"""filterpy's ExtendedKalmanFilter, imported without scipy.stats.

filterpy.kalman takes one name from filterpy.stats, `logpdf` (its filters' log_likelihood, which this
project never reads), and filterpy.stats imports scipy.stats: about 0.65 s of the start of every process
that makes a filter (the controller, the scalar engine, each fleet or sweep worker). While filterpy.kalman
imports, a stand-in filterpy.stats offers `logpdf` (the real one, on its first call) and any other name
(the real module's); it is gone straight after, so whatever imports filterpy.stats later gets the real one.
The filter's arithmetic is filterpy's own, untouched.
"""

from __future__ import annotations

import importlib
import sys
import types


def _real_stats() -> types.ModuleType:
    if getattr(sys.modules.get("filterpy.stats"), "_sitl_iasmc_stand_in", False):
        del sys.modules["filterpy.stats"]
    return importlib.import_module("filterpy.stats")


def _stand_in() -> types.ModuleType:
    module = types.ModuleType("filterpy.stats", "stand-in while filterpy.kalman imports (sitl_iasmc)")

    def logpdf(*args, **kwargs):
        return _real_stats().logpdf(*args, **kwargs)

    def __getattr__(name: str):  # a name filterpy may take one day; not the import system's questions
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(_real_stats(), name)

    module.logpdf = logpdf
    module.__getattr__ = __getattr__
    module._sitl_iasmc_stand_in = True
    return module


def extended_kalman_filter() -> type:
    if "filterpy.kalman" not in sys.modules and "filterpy.stats" not in sys.modules:
        sys.modules["filterpy.stats"] = _stand_in()
        try:
            importlib.import_module("filterpy.kalman")
        finally:
            if getattr(sys.modules.get("filterpy.stats"), "_sitl_iasmc_stand_in", False):
                del sys.modules["filterpy.stats"]
    from filterpy.kalman import ExtendedKalmanFilter

    return ExtendedKalmanFilter
