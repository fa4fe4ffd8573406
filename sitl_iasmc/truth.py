"""The vehicle that flies: a flight's plant-side values, where they differ from what the controller believes.

`[truth]` sets plant-side keys (params.TRUTH_KEYS) explicitly; `[uncertainty]` draws them per flight from
its distributions. `plant_params(params, seed)` is the Params the vehicle is built from (plant, rotors,
disturbance, sensors); the controller, outer loop, EKF, ESMC predictor and mixer are built from `params`
itself, so they keep the believed (nominal) values. Unset, `plant_params` returns `params` unchanged: a
run is bit for bit what it was before truth existed.

Draws come from a stream of their own, one per key, derived from the flight's seed and the key's name
(never from the noise streams of vehicle/noise.py, whose realisation is unchanged): a flight's truth is
the same whichever other keys the set holds, whichever batch or worker flies it, and the same seed gives
every controller (and every tuning candidate) the same vehicle. An explicit `truth.K` wins over the
draw for K. Pure: no I/O, no clock (docs/architecture.md, section 6).
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from typing import Any

import numpy as np

from sitl_iasmc.params import Draw, Params

UNCERTAINTY_STREAM = 0x7472757468  # "truth": the spawn key that sets these streams apart from the noise's


def _stream(seed: int, key: str) -> np.random.Generator:
    ss = np.random.SeedSequence(seed, spawn_key=(UNCERTAINTY_STREAM, zlib.crc32(key.encode())))
    return np.random.Generator(np.random.PCG64(ss))


def _sample(draw: Draw, u: float, z: float) -> float:
    """A value (or factor) of `draw` from a uniform u in [0, 1) and a standard normal z."""
    if draw.dist == "uniform":
        return draw.a + (draw.b - draw.a) * u
    if draw.dist == "loguniform":
        return math.exp(math.log(draw.a) + (math.log(draw.b) - math.log(draw.a)) * u)
    return draw.a + draw.b * max(-3.0, min(3.0, z))  # normal, clipped at 3 sd (a draw beyond is set to the bound)


def nominal(params: Params, key: str) -> Any:
    section, name = key.split(".", 1)
    return getattr(getattr(params, section), name)


def drawn(params: Params, seed: int) -> dict[str, Any]:
    """The values [uncertainty] draws for this seed, per key (a float or a 3-tuple), before [truth] wins."""
    unc = params.uncertainty
    if not unc.active:
        return {}
    out: dict[str, Any] = {}
    for key, draw in unc.draws:
        rng = _stream(seed, key)
        base = nominal(params, key)
        u, z = rng.random(3), rng.standard_normal(3)  # always three: a key's draw does not depend on its width
        per_axis = draw if isinstance(draw, tuple) else (draw, draw, draw)
        vals = [_sample(d, float(u[a]), float(z[a])) for a, d in enumerate(per_axis)]
        if isinstance(base, tuple):
            out[key] = tuple(b * v if d.relative else v for b, v, d in zip(base, vals, per_axis))
        else:
            out[key] = base * vals[0] if per_axis[0].relative else vals[0]
    return out


def values(params: Params, seed: int) -> dict[str, Any]:
    """The plant-side values this flight's vehicle has, for every key [truth] or [uncertainty] names."""
    out = drawn(params, seed)
    out.update(dict(params.truth.values))
    return out


def perturbed(params: Params) -> bool:
    """Whether a flight of these params may fly a vehicle other than the one its controller believes in."""
    return bool(params.truth.values) or params.uncertainty.active


def plant_params(params: Params, seed: int) -> Params:
    """The Params the vehicle of this flight is built from: the believed ones with its truth applied."""
    if not perturbed(params):
        return params
    by_section: dict[str, dict[str, Any]] = {}
    for key, v in values(params, seed).items():
        section, name = key.split(".", 1)
        by_section.setdefault(section, {})[name] = v
    changes = {s: dataclasses.replace(getattr(params, s), **kv) for s, kv in by_section.items()}
    return params.replace(**changes)


def group(params: Params, seed: int) -> dict[str, Any] | None:
    """metrics.json's `truth` group: each key's value on this flight (3-lists per axis); None if unset."""
    if not perturbed(params):
        return None
    return {k: list(v) if isinstance(v, tuple) else v for k, v in sorted(values(params, seed).items())}


def with_truth(params: Params, values: dict[str, Any], draws: bool = False) -> Params:
    """params whose vehicle has these plant-side values (and, unless `draws`, nothing drawn)."""
    merged = {**dict(params.truth.values), **values}
    t = dataclasses.replace(params.truth, values=tuple(sorted(merged.items())))
    u = params.uncertainty if draws else dataclasses.replace(params.uncertainty, enabled=False)
    return params.replace(truth=t, uncertainty=u)


def extremes(params: Params) -> list[tuple[str, str, Any]]:
    """The faces of the [uncertainty] set: each key at the low and at the high end of its distribution
    (a normal's at 3 sd; every axis of a 3-vector key at once), the others nominal: (key, "low"|"high",
    value). What `tune` flies beside the draws so that a candidate holds the whole set, not its middle."""
    out = []
    for key, draw in params.uncertainty.draws:
        per_axis = draw if isinstance(draw, tuple) else (draw, draw, draw)
        base = nominal(params, key)
        for end, pick in (("low", 0), ("high", 1)):
            vals = [d.bounds[pick] for d in per_axis]
            if isinstance(base, tuple):
                v: Any = tuple(b * x if d.relative else x for b, x, d in zip(base, vals, per_axis))
            else:
                v = base * vals[0] if per_axis[0].relative else vals[0]
            out.append((key, end, v))
    return out
