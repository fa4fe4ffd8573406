"""filterpy's ExtendedKalmanFilter, imported without the rest of filterpy.

`import filterpy.kalman` runs filterpy/__init__.py, which imports every subpackage: filterpy.stats brings
scipy.stats (about 0.65 s), filterpy.discrete_bayes scipy.ndimage (about 0.1 s), at the start of every
process that makes a filter (the controller, the scalar engine, each fleet or sweep worker), and the
EKF needs none of them. filterpy.kalman takes one name from filterpy.stats, `logpdf` (its filters'
log_likelihood, which this project never reads). While filterpy.kalman imports, each such subpackage is
a stand-in that offers any name from the real module, imported on first use (and filterpy.stats a `logpdf`
that does so on its first call); the stand-ins are gone straight after, so whatever imports one of them
later gets the real one. The filter's arithmetic is filterpy's own, untouched.
"""

from __future__ import annotations

import importlib
import sys
import types

# what filterpy/__init__.py imports besides filterpy.common and filterpy.kalman, which the EKF uses
NOT_NEEDED = ("discrete_bayes", "gh", "hinfinity", "leastsq", "memory", "monte_carlo", "stats")


def _real(name: str) -> types.ModuleType:
    if getattr(sys.modules.get(name), "_sitl_iasmc_stand_in", False):
        del sys.modules[name]
    return importlib.import_module(name)


def _stand_in(name: str) -> types.ModuleType:
    module = types.ModuleType(name, "stand-in while filterpy.kalman imports (sitl_iasmc)")

    def __getattr__(attr: str):  # a name filterpy may take one day; not the import system's questions
        if attr.startswith("__"):
            raise AttributeError(attr)
        return getattr(_real(name), attr)

    if name == "filterpy.stats":  # `from filterpy.stats import logpdf` while filterpy.kalman imports

        def logpdf(*args, **kwargs):
            return _real(name).logpdf(*args, **kwargs)

        module.logpdf = logpdf
    module.__getattr__ = __getattr__
    module._sitl_iasmc_stand_in = True
    return module


def extended_kalman_filter() -> type:
    names = [f"filterpy.{sub}" for sub in NOT_NEEDED]
    if "filterpy" not in sys.modules and not any(n in sys.modules for n in names):
        for name in names:
            sys.modules[name] = _stand_in(name)
        try:
            importlib.import_module("filterpy.kalman")
        finally:
            for name in names:
                if getattr(sys.modules.get(name), "_sitl_iasmc_stand_in", False):
                    del sys.modules[name]
    from filterpy.kalman import ExtendedKalmanFilter

    return ExtendedKalmanFilter
