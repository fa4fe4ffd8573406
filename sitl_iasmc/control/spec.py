"""What a controller is: one module declaring a `Controller` (its spec); everything else reads the spec.

A controller is the inner (rate) loop of the companion computer: the estimator, the reference, the outer
attitude loop and the mixer around it are the project's. Its spec declares

- `name`: what `--controller NAME` says; also its parameter section `[NAME]`;
- `params`: the section, a frozen dataclass whose fields are made with `gain(...)`: unit, allowed range,
  doc, parameter-protocol name and range, tuning bounds. `params`, `--set`, the parameter protocol and
  `tune` read them from here;
- `constants(gains, inertia) -> floats` and `initial(gains) -> floats`: the law's constants (from the
  gains and the inertia the controller believes) and its state at the start of a flight, both as flat
  sequences of floats; `state` names the blocks of the state (for telemetry and for reading it);
- `step(c, s, rate, rate_sp, rate_sp_dot, inertia, limit, dt, saturation) -> (torque, sliding, saturated)`:
  one update, a law (sitl_iasmc/laws.py: floats, tuples, `math`, indexing `c` and `s`; it writes its new
  state into `s`). The scalar engine and the processes call it with lists; the fleet kernel compiles it
  with numba and calls it with array rows. One function, so both engines fly the same controller;
- what its telemetry means: `sliding` (a 3-vector the law returns: s for a sliding mode, the rate error
  for a PID) and `gain_block` (the state or constants block shown as the "gain", if any).

`RateLoop` runs a spec in the scalar engine and the processes (PX4's RateControl shape: update, reset,
status, set_gains, set_torque_limit, set_saturation).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from sitl_iasmc.control.rate import RateStatus, Vec3
from sitl_iasmc.params import ParamError, _spec, update_section, value_text

# The widest constants and state a controller may have: the fleet kernel keeps fixed-width rows.
MAX_CONSTANTS = 64
MAX_STATE = 64


class Tune(NamedTuple):
    """How `tune` searches a key: its short name, bounds and scale (tune/space.py explains the scales);
    `kind`: value | k_fraction (searched as a fraction of k_max) | k_fixed (sets k_max to the same value)."""

    name: str
    lo: float
    hi: float
    scale: str = "log"
    knee: float = 0.0
    kind: str = "value"
    order: int = 0  # the search's dimensions: by order, then in the section's order


class Protocol(NamedTuple):
    """The key over MAVLink's parameter protocol: a prefix (the axis letter P, Q or R is appended for a
    3-vector; at most 16 characters in all) and the range a PARAM_SET may set."""

    prefix: str
    lo: float
    hi: float


def gain(
    default: Any,
    *,
    unit: str = "",
    doc: str = "",
    check: str = "",
    choices: tuple[str, ...] = (),
    param: Protocol | tuple | None = None,
    tune: Tune | tuple | None = None,
) -> Any:
    """A field of a controller's section: its default, unit, doc, allowed range (`check`: positive,
    nonneg; or `choices`), parameter-protocol name (`param`) and tuning bounds (`tune`)."""
    more = {}
    if param is not None:
        more["param"] = Protocol(*param)
    if tune is not None:
        more["tune"] = Tune(*tune)
    return _spec(default, check=check, choices=choices, doc=doc, unit=unit, **more)


def blocks(*named: tuple[str, int]) -> dict[str, tuple[int, int]]:
    """Consecutive named blocks -> {name: (start, width)}."""
    out, at = {}, 0
    for name, width in named:
        out[name] = (at, width)
        at += width
    return out


@dataclass(frozen=True)
class Controller:
    """A controller's spec (see the module's doc)."""

    name: str
    params: type
    state: tuple[tuple[str, int], ...]
    constants: Callable[[Any, Vec3], Sequence[float]]
    initial: Callable[[Any], Sequence[float]]
    step: Callable
    summary: str = ""
    sliding: str = "s, the sliding variable (rad/s)"
    gain_block: str = ""  # a block of `state` shown as the gain ("" = none)
    gain_bound_key: str = ""  # the key bounding the gain (figures draw it), e.g. "k_max"
    check: Callable[[Any, str], None] | None = None  # rules between keys: raise ParamError
    retune: Callable[[Any, list], None] | None = None  # what a live gain change does to the state
    tunes_outer_loop: bool = False  # `tune --controller NAME` searches the outer loop's kp, kd by default
    source: str = field(default="", compare=False)  # where it came from: built in, an entry point, a path

    @property
    def section(self) -> str:
        return self.name

    @property
    def state_blocks(self) -> dict[str, tuple[int, int]]:
        return blocks(*self.state)

    @property
    def state_width(self) -> int:
        return sum(w for _, w in self.state)

    def loop(self, gains: Any, inertia_kg_m2: Vec3, torque_limit_nm: Vec3) -> RateLoop:
        """This controller as a rate loop, with these gains (its section), inertia and torque limits."""
        return RateLoop(self, gains, inertia_kg_m2, torque_limit_nm)


class RateLoop:
    """A controller's spec run in Python: the scalar engine's and the processes' rate loop."""

    def __init__(self, spec: Controller, gains: Any, inertia_kg_m2: Vec3, torque_limit_nm: Vec3):
        self.spec = spec
        self.section = spec.name
        self.inertia = tuple(inertia_kg_m2)
        self.limit = tuple(torque_limit_nm)
        self._gains = gains
        self.constants = list(spec.constants(gains, self.inertia))
        self.reset()

    @property
    def gains(self) -> Any:
        return self._gains

    def set_gains(self, gains: Any = None, **changes: Any) -> Any:
        """Replace the gains (a whole section, or some keys of it), validated like loaded parameters;
        returns the gains now in effect. A ParamError leaves the old gains."""
        base = gains if gains is not None else self._gains
        new = update_section(base, self.section, changes, f"the {self.section} gains")
        self._gains = new
        self.constants = list(self.spec.constants(new, self.inertia))
        if self.spec.retune is not None:
            self.spec.retune(new, self.state)
        return new

    def set_torque_limit(self, limit_nm: Vec3) -> None:
        if len(limit_nm) != 3 or not all(v > 0.0 for v in limit_nm):
            raise ParamError(f"torque limit must be three numbers > 0 (got {value_text(list(limit_nm))})")
        self.limit = tuple(float(v) for v in limit_nm)  # type: ignore[assignment]

    def set_saturation(self, saturation: Vec3) -> None:
        """The allocator's saturation of the last command, per axis (+1, -1, 0); used by the next update."""
        self.saturation = saturation

    def reset(self) -> None:
        self.saturation: Vec3 = (0.0, 0.0, 0.0)
        self.state = [float(v) for v in self.spec.initial(self._gains)]
        self._status = RateStatus((0.0, 0.0, 0.0), self._gain(), (0.0, 0.0, 0.0), (False, False, False))

    def update(self, rate: Vec3, rate_sp: Vec3, rate_sp_dot: Vec3, dt: float) -> Vec3:
        torque, sliding, saturated = self.spec.step(
            self.constants, self.state, rate, rate_sp, rate_sp_dot, self.inertia, self.limit, dt, self.saturation
        )
        self._status = RateStatus(sliding, self._gain(), torque, saturated)
        return torque

    def status(self) -> RateStatus:
        return self._status

    def _gain(self) -> Vec3:
        if not self.spec.gain_block:
            return (0.0, 0.0, 0.0)
        return self.block(self.spec.gain_block)  # type: ignore[return-value]

    def block(self, name: str) -> tuple[float, ...]:
        """A named block of the state (e.g. `k`, `integral`)."""
        at, width = self.spec.state_blocks[name]
        return tuple(self.state[at : at + width])

    def __setattr__(self, name: str, value: Any) -> None:
        spec = self.__dict__.get("spec")
        if spec is not None and name in spec.state_blocks:  # loop.k = [...] sets that block of the state
            at, width = spec.state_blocks[name]
            if len(value) != width:
                raise ValueError(f"{spec.name}'s {name} has {width} values (got {len(value)})")
            self.state[at : at + width] = [float(v) for v in value]
            return
        object.__setattr__(self, name, value)

    def __getattr__(self, name: str) -> Any:
        # the state's blocks read as attributes (loop.k, loop.integral), as the loops' own fields did
        if name.startswith("_") or name == "spec":
            raise AttributeError(name)
        blocks_ = self.spec.state_blocks
        if name in blocks_:
            return list(self.block(name))
        raise AttributeError(f"{type(self).__name__} of {self.spec.name} has no {name!r}")
