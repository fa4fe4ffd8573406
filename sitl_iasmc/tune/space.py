"""What `tune` searches: each controller's gains, their bounds and scales, and the map between a point of
the unit cube (what the optimisers see) and the parameters a candidate flies with.

Roll and pitch share one value of each per-axis gain (the airframe, disturbance and sensors are the same
on both axes; the paper gives them the same gains), yaw has its own: a gain is two dimensions, `NAME.rp`
and `NAME.y`, or one for a scalar. Scales: `log` (lo > 0: equal steps are equal ratios), `log0` for a gain
whose natural value may be 0 (the SMC's boundary layer, 0 = sign(s); the PID's I and D): v = knee
((1 + hi/knee)^u - 1), so 0 at u = 0 and like a log scale above the knee; `linear` for user bounds from 0.

Bounds are part of the documentation (README, "Tuning"; `sitl-iasmc tune --help` lists them); `--gains
NAME=LO:HI` replaces one. The start (the values in effect after --scenario, --config and --set) must
lie within the bounds of every gain tuned: it is the optimisers' first point.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, get_origin, get_type_hints

from sitl_iasmc.params import LazyMapping, ParamError, Params, update_section

GROUPS = ("rp", "y")  # roll and pitch together, yaw


@dataclass(frozen=True)
class Gain:
    """One tuned gain: its short name, where it lives, its bounds and scale."""

    name: str
    section: str
    key: str
    lo: float
    hi: float
    scale: str = "log"  # log | log0 | linear
    knee: float = 0.0  # log0's
    unit: str = ""
    doc: str = ""
    per_axis: bool = True
    kind: str = "value"  # value | k_fraction (k_init / k_max) | k_fixed (k_init = k_max)

    @property
    def dims(self) -> tuple[str, ...]:
        return tuple(f"{self.name}.{g}" for g in GROUPS) if self.per_axis else (self.name,)

    def to_unit(self, v: float) -> float:
        if self.scale == "log":
            return math.log(v / self.lo) / math.log(self.hi / self.lo)
        if self.scale == "log0":
            return math.log1p(v / self.knee) / math.log1p(self.hi / self.knee)
        return (v - self.lo) / (self.hi - self.lo)

    def from_unit(self, u: float) -> float:
        u = float(u)
        if u <= 0.0 or u >= 1.0:
            return self.lo if u <= 0.0 else self.hi
        if self.scale == "log":
            v = self.lo * (self.hi / self.lo) ** u
        elif self.scale == "log0":
            v = self.knee * math.expm1(u * math.log1p(self.hi / self.knee))
        else:
            v = self.lo + u * (self.hi - self.lo)
        return min(self.hi, max(self.lo, v))  # never past a bound by rounding (k_init / k_max <= 1)

    def bounds_text(self) -> str:
        scale = f"log above {self.knee:g}" if self.scale == "log0" else self.scale
        return f"[{self.lo:g}, {self.hi:g}] {self.unit} ({scale})".replace("  ", " ")


def _g(name, section, key, lo, hi, unit, doc, scale="log", knee=0.0, per_axis=True, kind="value") -> Gain:
    return Gain(name, section, key, lo, hi, scale, knee, unit, doc, per_axis, kind)


OUTER = (
    _g("kp", "outer_loop", "kp", 0.5, 60.0, "1/s", "outer loop (attitude) P"),
    _g("kd", "outer_loop", "kd", 0.01, 10.0, "", "outer loop D"),
)


def gains_of(controller: str) -> tuple[Gain, ...]:
    """The gains `tune --controller NAME` searches: every key of its section with tuning bounds (its spec's
    `gain(..., tune=...)`), then the outer loop's where the spec says it tunes them by default."""
    from sitl_iasmc.control import registry

    spec = registry.get(controller)
    hints = get_type_hints(spec.params)
    out = []
    for f in sorted(
        dataclasses.fields(spec.params), key=lambda f: f.metadata["tune"].order if "tune" in f.metadata else 0
    ):
        t = f.metadata.get("tune")
        if t is None:
            continue
        per_axis = get_origin(hints[f.name]) is tuple
        doc = f.metadata.get("doc", "")
        unit = "x k_max" if t.kind == "k_fraction" else f.metadata.get("unit", "")
        out.append(Gain(t.name, spec.section, f.name, t.lo, t.hi, t.scale, t.knee, unit, doc, per_axis, t.kind))
    return (*out, *OUTER) if spec.tunes_outer_loop else tuple(out)


def _controller_names() -> tuple[str, ...]:
    from sitl_iasmc.control import registry

    return registry.names()


GAINS: Mapping[str, tuple[Gain, ...]] = LazyMapping(_controller_names, gains_of)  # every controller's


@dataclass(frozen=True)
class Space:
    controller: str
    gains: tuple[Gain, ...]

    @property
    def dims(self) -> tuple[str, ...]:
        return tuple(d for g in self.gains for d in g.dims)

    @property
    def sections(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(g.section for g in self.gains))

    def describe(self) -> list[dict[str, Any]]:
        return [
            {"name": g.name, "key": f"{g.section}.{g.key}", "lo": g.lo, "hi": g.hi, "scale": g.scale, "knee": g.knee}
            | ({"as": "k_init / k_max"} if g.kind == "k_fraction" else {})
            | ({"as": "k_init = k_max"} if g.kind == "k_fixed" else {})
            for g in self.gains
        ]

    # --- values <-> unit cube ------------------------------------------------------------------------

    def values_of(self, params: Params) -> dict[str, float]:
        """Each dimension's value in params (roll's for the roll-and-pitch group)."""
        out: dict[str, float] = {}
        for g in self.gains:
            v = getattr(getattr(params, g.section), g.key)
            if g.kind == "k_fraction":
                kmax = getattr(params, g.section).k_max
                v = tuple(a / b if b > 0 else math.inf for a, b in zip(v, kmax))
            vals = (v[0], v[2]) if g.per_axis else (v,)
            out.update(zip(g.dims, (float(x) for x in vals)))
        return out

    def to_unit(self, values: dict[str, float]) -> list[float]:
        return [g.to_unit(values[d]) for g in self.gains for d in g.dims]

    def from_unit(self, u) -> dict[str, float]:
        it = iter(u)
        return {d: g.from_unit(next(it)) for g in self.gains for d in g.dims}

    def apply(self, params: Params, values: dict[str, float]) -> Params:
        """params with the tuned gains set to values, each section validated by update_section (the
        check every controller's set_gains makes)."""
        changes: dict[str, dict[str, Any]] = {}
        fractions = []
        for g in self.gains:
            vals = [values[d] for d in g.dims]
            v: Any = (vals[0], vals[0], vals[1]) if g.per_axis else vals[0]
            if g.kind == "k_fraction":
                fractions.append((g, v))
                continue
            changes.setdefault(g.section, {})[g.key] = v
            if g.kind == "k_fixed":
                changes[g.section]["k_max"] = v
        for g, frac in fractions:  # k_init = fraction x the candidate's k_max (tuned or not)
            kmax = changes.get(g.section, {}).get("k_max", getattr(params, g.section).k_max)
            changes.setdefault(g.section, {})["k_init"] = tuple(f * k for f, k in zip(frac, kmax))
        updates = {
            s: update_section(getattr(params, s), s, c, f"the {self.controller} tuner's candidate")
            for s, c in changes.items()
        }
        return params.replace(**updates)

    def tuned_keys(self) -> list[tuple[str, str]]:
        keys = []
        for g in self.gains:
            keys.append((g.section, g.key))
            if g.kind == "k_fixed":
                keys.append((g.section, "k_max"))
        return list(dict.fromkeys(keys))


def names(controller: str) -> list[str]:
    return [g.name for g in GAINS[controller]]


def _parse_bounds(item: str, gain: Gain) -> Gain:
    text = item.split("=", 1)[1]
    try:
        lo_s, hi_s = text.split(":")
        lo, hi = float(lo_s), float(hi_s)
    except ValueError:
        raise ParamError(f"--gains {item}: expected {gain.name}=LO:HI (e.g. {gain.name}=0.5:50)") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo < 0 or hi <= lo:
        raise ParamError(f"--gains {item}: bounds must be finite with 0 <= LO < HI (got {lo:g}:{hi:g})")
    if gain.kind == "k_fraction" and hi > 1:
        raise ParamError(f"--gains {item}: k_init is searched as a fraction of k_max: HI must be <= 1")
    if lo > 0:
        return dataclasses.replace(gain, lo=lo, hi=hi, scale="log")
    if gain.scale == "log0":
        return dataclasses.replace(gain, lo=0.0, hi=hi)
    return dataclasses.replace(gain, lo=0.0, hi=hi, scale="linear")


def resolve(controller: str, gains_flag: str | None) -> Space:
    """The controller's space, narrowed by --gains (names, each optionally NAME=LO:HI)."""
    from sitl_iasmc.control import registry

    controller = registry.canonical(controller)
    own = gains_of(controller)
    if not gains_flag:
        if not own:
            raise ParamError(f"--controller {controller}: its section declares no tuning bounds (gain(..., tune=...))")
        return Space(controller, own)
    # the outer loop's gains may be tuned with any controller (the IASMC's default space holds them)
    table = {g.name: g for g in (*own, *OUTER)}
    chosen: dict[str, Gain] = {}
    for item in (s.strip() for s in gains_flag.split(",")):
        if not item:
            raise ParamError(f"--gains {gains_flag}: an empty name")
        name = item.split("=", 1)[0].strip()
        if name not in table:
            close = [n for n in table if n.lower() == name.lower()]  # `d` is D, not kd
            close = close or difflib.get_close_matches(name, list(table), n=1, cutoff=0.4)
            close = close or difflib.get_close_matches(name.lower(), [n.lower() for n in table], n=1, cutoff=0.4)
            hint = f"did you mean {next(n for n in table if n.lower() == close[0].lower())}? " if close else ""
            raise ParamError(
                f"--gains: unknown gain {name!r} of the {controller} tuner ({hint}known: {', '.join(table)})"
            )
        if name in chosen:
            raise ParamError(f"--gains: {name} is given twice")
        chosen[name] = _parse_bounds(item, table[name]) if "=" in item else table[name]
    ordered = tuple(chosen[n] for n in table if n in chosen)  # the table's order, whatever the flag's
    return Space(controller, ordered)


def check_start(space: Space, params: Params) -> list[str]:
    """The start must lie within every tuned gain's bounds (one ParamError naming the first that does
    not); returns notes (pitch not equal to roll: the tuner ties them, starting from roll's)."""
    notes = []
    for g in space.gains:
        section = getattr(params, g.section)
        raw = getattr(section, g.key)
        if g.kind == "k_fraction":
            kmax = section.k_max
            if any(k <= 0 for k in kmax):
                raise ParamError(f"{g.section}.k_max must be > 0 to tune k_init as a fraction of it (got {kmax})")
            vals = tuple(a / b for a, b in zip(raw, kmax))
        else:
            vals = raw if g.per_axis else (raw,)
        if g.kind == "k_fixed" and section.k_max != section.k_init:
            notes.append(f"{g.section}.k_max {section.k_max} differs from k_init: the tuner sets both to its k")
        if g.per_axis and vals[1] != vals[0]:
            notes.append(
                f"{g.section}.{g.key}: pitch ({vals[1]:g}) differs from roll ({vals[0]:g}); "
                "the tuner gives them one value, starting from roll's"
            )
        for axis, v in zip(("roll", "pitch", "yaw") if g.per_axis else ("",), vals):
            if not g.lo <= v <= g.hi:
                what = f"{g.section}.{g.key}" + (f" ({axis})" if axis else "")
                frac = " / k_max" if g.kind == "k_fraction" else ""
                raise ParamError(
                    f"the bounds of {g.name}, {g.bounds_text()}, exclude the start {what}{frac} = {v:g} "
                    f"(widen them with --gains {g.name}=LO:HI, or start inside them)"
                )
    return notes
