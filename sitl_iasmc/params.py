"""Every parameter of a run, as frozen dataclasses, loaded from TOML with `--set` overrides.

Layers, later wins: the dataclass defaults (the paper-attitude values and the documented defaults for
what the paper omits), the scenario file `scenarios/NAME.toml`, an optional `--config FILE`, then each
`--set section.key=value`. Every layer is checked against the same schema: an unknown section or key,
a wrong type, NaN/inf, or a value out of its range stops with a `ParamError` naming key and source.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import re
import tomllib
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, get_args, get_origin, get_type_hints

Vec3 = tuple[float, float, float]


class ParamError(ValueError):
    """A parameter that cannot be used; the message names the key and where it came from."""


def value_text(value: Any) -> str:
    """A value as a user writes it after `--set KEY=` (TOML): `[-1.0, -1.0, -1.0]`, `true`, `0.01`,
    `'white'`; not Python's `(-1.0, -1.0, -1.0)` or `True`. What every message showing a value uses
    (ParamError's `(got ...)`), and `sitl-iasmc params` for its values."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(value_text(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {value_text(v)}" for k, v in value.items()) + "}"
    if isinstance(value, float):
        return (
            repr(float(value))
            if math.isfinite(value)
            else "nan"
            if math.isnan(value)
            else "inf"
            if value > 0
            else "-inf"
        )
    if isinstance(value, str):
        return repr(value)
    return str(value)


def _spec(
    default: Any, *, check: str = "", choices: tuple[str, ...] = (), doc: str = "", unit: str = "", **more: Any
) -> Any:
    """A field with a range check ('positive', 'nonneg', 'unit', 'positive_int') or a set of choices, its
    doc and its unit (where the name's suffix does not say it; `sitl-iasmc params` shows both); `more`:
    further metadata (a controller's parameter-protocol name and tuning bounds, control/spec.gain)."""
    return field(default=default, metadata={"check": check, "choices": choices, "doc": doc, "unit": unit, **more})


class LazyMapping(Mapping):
    """A read-only mapping whose keys and values are asked for when read (the specs load on first use)."""

    def __init__(self, keys: Callable[[], Iterable[str]], value: Callable[[str], Any]):
        self._keys, self._value = keys, value

    def __getitem__(self, key: str) -> Any:
        if key not in tuple(self._keys()):
            raise KeyError(key)
        return self._value(key)

    def __iter__(self) -> Iterator[str]:
        return iter(tuple(self._keys()))

    def __len__(self) -> int:
        return len(tuple(self._keys()))


@dataclass(frozen=True)
class ScenarioParams:
    name: str = _spec("paper-attitude", doc="the scenario's name (set by the scenario file)")
    duration_s: float = _spec(12.0, check="positive", doc="flight duration")
    control_dt_s: float = _spec(0.005, check="positive", doc="control period: one IMU sample and one command per step")
    physics_dt_s: float = _spec(
        0.001, check="positive", doc="physics (RK4) step; control_dt_s must be a whole multiple of it"
    )
    attitude_feedback: str = _spec(
        "ekf",
        choices=("ekf", "truth"),
        doc="what the controller feeds back: its estimator's attitude (ekf) or the truth",
    )
    estimator: str = _spec(
        "ekf",
        doc="the attitude estimator the controller feeds back (`--estimator NAME`): ekf, gyro, mahony, or an installed one",
    )
    seed: int = _spec(1, check="nonneg_int", doc="noise seed: every noise stream derives from it", unit="1")


@dataclass(frozen=True)
class ReferenceParams:
    """eta_d,i(t) = offset_i + sum_j amplitude_ij sin(freq_ij t + phase_ij); one harmonic per row."""

    kind: str = _spec(
        "sinusoid",
        choices=("sinusoid", "multi-harmonic"),
        doc="sinusoid (one harmonic per axis) or multi-harmonic (up to three)",
    )
    amplitude_deg: Vec3 = _spec((12.0, 10.0, 30.0), doc="amplitude of the first harmonic")
    freq_rad_s: Vec3 = _spec((0.6, 0.8, 0.35), check="nonneg", doc="angular frequency of the first harmonic")
    phase_rad: Vec3 = _spec((0.0, 0.25, -0.4), doc="phase of the first harmonic")
    # Extra harmonics of the multi-harmonic reference (paper-ekf); ignored by `sinusoid`.
    amplitude2_deg: Vec3 = _spec((0.0, 0.0, 0.0), doc="amplitude of the second harmonic (multi-harmonic)")
    freq2_rad_s: Vec3 = _spec((0.0, 0.0, 0.0), check="nonneg", doc="angular frequency of the second harmonic")
    phase2_rad: Vec3 = _spec((0.0, 0.0, 0.0), doc="phase of the second harmonic")
    amplitude3_deg: Vec3 = _spec((0.0, 0.0, 0.0), doc="amplitude of the third harmonic (multi-harmonic)")
    freq3_rad_s: Vec3 = _spec((0.0, 0.0, 0.0), check="nonneg", doc="angular frequency of the third harmonic")
    phase3_rad: Vec3 = _spec((0.0, 0.0, 0.0), doc="phase of the third harmonic")


@dataclass(frozen=True)
class AirframeParams:
    mass_kg: float = _spec(1.0, check="positive", doc="vehicle mass")
    inertia_kg_m2: Vec3 = _spec(
        (0.008, 0.008, 0.014), check="positive", doc="principal moments of inertia Jx, Jy, Jz (body axes)"
    )
    arm_length_m: float = _spec(0.20, check="positive", doc="rotor arm length l (centre to rotor)")
    thrust_coeff_n_s2: float = _spec(1.0e-5, check="positive", doc="rotor thrust coefficient b: thrust = b w^2")
    drag_coeff_nm_s2: float = _spec(2.0e-7, check="positive", doc="rotor drag coefficient d: yaw torque = d w^2")
    frame: str = _spec("plus", choices=("plus", "x"), doc="rotor layout: plus or x")
    linear_drag_n_s_m: float = _spec(0.0, check="nonneg", doc="translational drag (force per unit velocity)")
    gravity_m_s2: float = _spec(9.81, check="positive", doc="gravitational acceleration")


@dataclass(frozen=True)
class RotorParams:
    speed_min_rad_s: float = _spec(100.0, check="nonneg", doc="lowest rotor speed (idle)")
    speed_max_rad_s: float = _spec(900.0, check="positive", doc="highest rotor speed")
    motor_time_constant_s: float = _spec(0.0, check="nonneg", doc="first-order motor lag of the rotor speed; 0: none")


@dataclass(frozen=True)
class ActuatorParams:
    delay_s: float = _spec(0.008, check="nonneg", doc="transport delay between command and rotors")
    torque_limit_nm: Vec3 = _spec(
        (0.25, 0.25, 0.40),
        check="positive",
        doc="the controller's torque output limits (and the `torques` output's scale)",
    )


@dataclass(frozen=True)
class DisturbanceParams:
    model: str = _spec(
        "gauss-markov",
        choices=("gauss-markov", "white", "none"),
        doc="gauss-markov, white (a fresh sample per control step) or none",
    )
    sigma_nm: Vec3 = _spec((0.01, 0.01, 0.02), check="nonneg", doc="disturbance torque standard deviation per axis")
    correlation_time_s: float = _spec(0.1, check="positive", doc="Gauss-Markov correlation time")


@dataclass(frozen=True)
class SensorParams:
    gyro_noise_rad_s: Vec3 = _spec((0.001, 0.001, 0.002), check="nonneg", doc="gyro white noise per sample (1 sigma)")
    gyro_bias_rad_s: Vec3 = _spec((0.0, 0.0, 0.0), doc="constant gyro bias")
    gyro_bias_walk_rad_s_sqrt_s: Vec3 = _spec((0.0, 0.0, 0.0), check="nonneg", doc="gyro bias random walk")
    attitude_noise_deg: Vec3 = _spec((1.0, 1.0, 2.0), check="nonneg", doc="attitude measurement noise (1 sigma)")
    attitude_rate_hz: float = _spec(50.0, check="positive", doc="attitude measurement rate")
    accel_noise_m_s2: Vec3 = _spec(
        (0.02, 0.02, 0.02), check="nonneg", doc="accelerometer noise (HIGHRES_IMU; nothing in the loop reads it)"
    )
    mag_noise_gauss: Vec3 = _spec(
        (0.002, 0.002, 0.002), check="nonneg", doc="magnetometer noise (HIGHRES_IMU; nothing in the loop reads it)"
    )
    mag_field_ned_gauss: Vec3 = _spec((0.21, 0.0, 0.43), doc="the Earth's field in NED the magnetometer sees")


@dataclass(frozen=True)
class InitialParams:
    attitude_deg: Vec3 = _spec((0.0, 0.0, 0.0), doc="roll, pitch, yaw at t = 0")
    rates_deg_s: Vec3 = _spec((0.0, 0.0, 0.0), doc="body rates at t = 0")
    position_ned_m: Vec3 = _spec((0.0, 0.0, -10.0), doc="position at t = 0 (NED; -10: 10 m up)")


@dataclass(frozen=True)
class EkfParams:
    initial_angle_sigma_deg: float = _spec(5.0, check="positive", doc="prior angle sigma before the first measurement")
    initial_bias_sigma_rad_s: float = _spec(
        0.02, check="positive", doc="prior gyro-bias sigma (the paper's; an uncalibrated gyro)"
    )
    # Process noise of the bias random walk the filter assumes (it may differ from the simulated one).
    bias_walk_rad_s_sqrt_s: Vec3 = _spec(
        (1.0e-4, 1.0e-4, 1.0e-4),
        check="positive",
        doc="bias random walk the filter assumes (may differ from the simulated one)",
    )
    # Ours (not the paper's): the gyro was calibrated at rest for this long before the flight, as PX4 and
    # ArduPilot do at boot; 0 = not calibrated, the paper's prior initial_bias_sigma_rad_s.
    gyro_calibration_s: float = _spec(
        0.0,
        check="nonneg",
        doc="pre-flight gyro calibration at rest (s): the bias prior becomes the root sum of squares of gyro noise "
        "/ sqrt(samples averaged) and gyro_calibration_residual_rad_s; 0: initial_bias_sigma_rad_s (the paper's)",
    )
    # A calibration is never exact: the bias drifts between calibration and flight (temperature, turn-on
    # repeatability; a few 1e-3 rad/s for a MEMS gyro). The prior keeps room for it, so the filter goes
    # on estimating the bias the calibration left instead of taking it as zero.
    gyro_calibration_residual_rad_s: float = _spec(
        0.001,
        check="nonneg",
        doc="bias a gyro calibration leaves beyond its averaging noise (rad/s, 1 sigma); with gyro_calibration_s > 0",
    )


@dataclass(frozen=True)
class OuterLoopParams:
    kp: Vec3 = _spec((6.0, 6.0, 8.0), check="nonneg", doc="attitude P gain", unit="1/s")
    kd: Vec3 = _spec((2.0, 2.0, 2.5), check="nonneg", doc="attitude D gain on the angle-rate error", unit="1")
    rate_limit_deg_s: float = _spec(200.0, check="positive", doc="limit of each body-rate setpoint")
    feedforward: bool = _spec(True, doc="feed the reference's angle rate forward")
    # How the inner loop gets w_dot_d (an open choice of the paper): `analytic` from the reference's
    # derivatives, or `numeric` differencing of w_d. It feeds every rate loop, so it lives here.
    rate_sp_dot: str = _spec(
        "analytic",
        choices=("analytic", "numeric"),
        doc="w_dot_d for the inner loop: analytic (the reference's) or numeric (differenced)",
    )


@dataclass(frozen=True)
class LostControlParams:
    """When a flight counts as lost control (sitl_iasmc/metrics.py): after `start_s`, the angle error beyond
    `angle_bound_deg` on an axis for longer than `angle_window_s`, or a torque axis saturated on more than
    `saturated_share` of the steps of a `saturated_window_s` window. A diverged flight has lost control too."""

    start_s: float = _spec(1.0, check="nonneg", doc="the rule applies from this time on (s): start-up is not judged")
    angle_bound_deg: float = _spec(5.0, check="positive", doc="angle error bound (deg)")
    angle_window_s: float = _spec(0.5, check="positive", doc="longest time beyond the angle bound (s)")
    saturated_share: float = _spec(
        0.5,
        check="positive",
        doc="share of a window's steps with a torque axis at its limit that loses control",
        unit="1",
    )
    saturated_window_s: float = _spec(1.0, check="positive", doc="window of the saturation rule (s)")


# --- the vehicle that flies, where it differs from what the controller believes -------------------------

# The plant-side keys: what [truth] and [uncertainty] may name. They reach the plant, rotors, disturbance
# and sensors only (sitl_iasmc/truth.py); the controller, outer loop, EKF, predictor and mixer keep the
# section's own value (docs/architecture.md, section 6).
TRUTH_KEYS: tuple[str, ...] = (
    "airframe.mass_kg",
    "airframe.inertia_kg_m2",
    "airframe.arm_length_m",
    "airframe.thrust_coeff_n_s2",
    "airframe.drag_coeff_nm_s2",
    "airframe.linear_drag_n_s_m",
    "rotor.speed_min_rad_s",
    "rotor.speed_max_rad_s",
    "rotor.motor_time_constant_s",
    "actuator.delay_s",
    "disturbance.sigma_nm",
    "disturbance.correlation_time_s",
    "sensors.gyro_noise_rad_s",
    "sensors.gyro_bias_rad_s",
    "sensors.gyro_bias_walk_rad_s_sqrt_s",
    "sensors.attitude_noise_deg",
    "sensors.accel_noise_m_s2",
    "sensors.mag_noise_gauss",
)
DISTRIBUTIONS = ("uniform", "loguniform", "normal")


@dataclass(frozen=True)
class Draw:
    """One distribution of [uncertainty]: `uniform(a, b)`, `loguniform(a, b)` (log-uniform on [a, b]) or
    `normal(mean, sd)` (clipped at 3 sd); `... * nominal` multiplies the key's nominal (believed) value."""

    dist: str
    a: float
    b: float
    relative: bool = False

    def __str__(self) -> str:
        return f"{self.dist}({self.a:g}, {self.b:g})" + (" * nominal" if self.relative else "")

    @property
    def bounds(self) -> tuple[float, float]:
        """The smallest and largest value (or factor) the draw can give."""
        if self.dist == "normal":
            return self.a - 3.0 * self.b, self.a + 3.0 * self.b
        return self.a, self.b


_DRAW = re.compile(
    r"^\s*(?P<dist>[a-z]+)\s*\(\s*(?P<a>[^,()]+?)\s*,\s*(?P<b>[^,()]+?)\s*\)\s*(?P<rel>\*\s*nominal)?\s*$"
)


def parse_draw(text: Any, where: str) -> Draw:
    """A distribution from its text, or a ParamError naming where it came from."""
    form = "expected e.g. 'uniform(0.004, 0.016)', 'loguniform(0.5, 2) * nominal' or 'normal(1, 0.1) * nominal'"
    m = _DRAW.match(text) if isinstance(text, str) else None
    if m is None:
        raise ParamError(f"{where}: {form} (got {value_text(text)})")
    if m["dist"] not in DISTRIBUTIONS:
        close = difflib.get_close_matches(m["dist"], DISTRIBUTIONS, n=1)
        hint = f"did you mean {close[0]}? " if close else ""
        raise ParamError(f"{where}: unknown distribution {m['dist']!r} ({hint}known: {', '.join(DISTRIBUTIONS)})")
    try:
        a, b = float(m["a"]), float(m["b"])
    except ValueError:
        raise ParamError(f"{where}: {form} (got {value_text(text)})") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ParamError(f"{where}: the bounds must be finite (got {value_text(text)})")
    if m["dist"] == "normal" and not b >= 0:
        raise ParamError(f"{where}: normal's standard deviation must be >= 0 (got {b:g})")
    if m["dist"] != "normal" and not a <= b:
        raise ParamError(f"{where}: {m['dist']}'s low bound must not exceed its high bound (got {a:g}, {b:g})")
    if m["dist"] == "loguniform" and not a > 0:
        raise ParamError(f"{where}: loguniform needs bounds > 0 (got {a:g})")
    return Draw(m["dist"], a, b, m["rel"] is not None)


@dataclass(frozen=True)
class TruthParams:
    """[truth]: plant-side keys (TRUTH_KEYS) at the value the vehicle really has; (key, value) pairs, sorted."""

    values: tuple[tuple[str, Any], ...] = ()

    def get(self, key: str) -> Any:
        return dict(self.values).get(key)


@dataclass(frozen=True)
class UncertaintyParams:
    """[uncertainty]: per plant-side key, the distribution each flight's truth is drawn from (one Draw, or
    three for the axes of a 3-vector key; a single Draw draws each axis on its own). `enabled = false`
    flies the nominal plant."""

    enabled: bool = True
    draws: tuple[tuple[str, Any], ...] = ()

    @property
    def active(self) -> bool:
        return self.enabled and bool(self.draws)


def flatten_keys(values: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """`{"airframe": {"mass_kg": 1}}` and `{"airframe.mass_kg": 1}` alike as dotted keys (TOML's dotted
    and quoted keys, and nested tables, read the same)."""
    out = {}
    for key, v in values.items():
        if isinstance(v, dict):
            out.update(flatten_keys(v, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = v
    return out


def _plant_field(section: str, key: str, full: str, source: str) -> tuple[Any, dataclasses.Field]:
    """(type, field) of the plant-side key `key` named as `section.key` (e.g. truth.actuator.delay_s)."""
    if key not in TRUTH_KEYS:
        close = difflib.get_close_matches(key, TRUTH_KEYS, n=1)
        hint = f"did you mean {section}.{close[0]}? " if close else ""
        raise ParamError(
            f"unknown key {full} in {source} ({hint}[{section}] takes the plant-side keys: {', '.join(TRUTH_KEYS)})"
        )
    sec, name = key.split(".", 1)
    cls = SECTIONS[sec]
    return get_type_hints(cls)[name], {f.name: f for f in dataclasses.fields(cls)}[name]


def _apply_truth(base: TruthParams, values: dict[str, Any], source: str) -> TruthParams:
    merged = dict(base.values)
    for key, raw in flatten_keys(values).items():
        full = f"truth.{key}"
        tp, f = _plant_field("truth", key, full, source)
        value = _coerce(raw, tp, full, source)
        _check(value, f, full, source)
        merged[key] = value
    return TruthParams(tuple(sorted(merged.items())))


def _apply_uncertainty(base: UncertaintyParams, values: dict[str, Any], source: str) -> UncertaintyParams:
    enabled, draws = base.enabled, dict(base.draws)
    for key, raw in flatten_keys(values).items():
        full = f"uncertainty.{key}"
        if key == "enabled":
            enabled = _coerce(raw, bool, full, source)
            continue
        tp, f = _plant_field("uncertainty", key, full, source)
        if isinstance(raw, str) and raw.strip().lower() == "none":
            draws.pop(key, None)  # `--set uncertainty.KEY=none` takes a key out of the set
            continue
        if tp is str or tp is bool or tp is int:
            raise ParamError(f"{full} in {source}: only numeric keys can be drawn")
        where = f"{full} in {source}"
        if isinstance(raw, (list, tuple)):
            if not _is_vec3(tp) or len(raw) != 3:
                raise ParamError(f"{where}: a list needs a 3-vector key and 3 distributions (got {value_text(raw)})")
            draw: Any = tuple(parse_draw(r, where) for r in raw)
        else:
            draw = parse_draw(raw, where)
        for d in draw if isinstance(draw, tuple) else (draw,):
            lo, hi = d.bounds
            if d.relative and (hi < 0.05 or lo > 20.0):
                raise ParamError(
                    f"{where}: {d} draws {lo:g}-{hi:g} times the believed value: write the bounds as factors "
                    f"(e.g. uniform(0.5, 2) * nominal), or drop '* nominal' for absolute bounds"
                )
            check = f.metadata.get("check", "")
            if check == "positive" and not lo > 0 or check == "nonneg" and not lo >= 0:
                raise ParamError(
                    f"{where}: {d} reaches {lo:g}; the key must be {'> 0' if check == 'positive' else '>= 0'}"
                )
        draws[key] = draw
    return UncertaintyParams(enabled, tuple(sorted(draws.items())))


# The sections every run has; each controller's own section ([iasmc], [pid], ... and any a user adds) comes
# from its spec (sitl_iasmc/control/registry.py) and sits between outer_loop and lost_control.
BASE_SECTIONS: dict[str, type] = {
    "scenario": ScenarioParams,
    "reference": ReferenceParams,
    "airframe": AirframeParams,
    "rotor": RotorParams,
    "actuator": ActuatorParams,
    "disturbance": DisturbanceParams,
    "sensors": SensorParams,
    "initial": InitialParams,
    "ekf": EkfParams,
    "outer_loop": OuterLoopParams,
    "lost_control": LostControlParams,
}


def _controller_specs() -> dict[str, Any]:
    from sitl_iasmc.control import registry  # (the controllers' modules import this one)

    return registry.controllers()


def _plugin_sections() -> dict[str, type]:
    """The sections the controllers and estimators bring: section name -> its dataclass."""
    from sitl_iasmc.estimation import registry as estimators

    out = {name: spec.params for name, spec in _controller_specs().items()}
    out.update({s.section: s.params for s in estimators.estimators().values() if s.params is not None})
    return out


def _all_sections() -> dict[str, type]:
    """Every section by name, in the order files and `params` list them: the base sections with the
    controllers' and estimators' between outer_loop and lost_control."""
    out = {k: v for k, v in BASE_SECTIONS.items() if k != "lost_control"}
    out.update(_plugin_sections())
    out["lost_control"] = LostControlParams
    return out


SECTIONS: Mapping[str, type] = LazyMapping(lambda: _all_sections(), lambda key: _all_sections()[key])
_DEFAULTS: dict[type, Any] = {}


def _default(cls: type) -> Any:
    if cls not in _DEFAULTS:
        _DEFAULTS[cls] = cls()
    return _DEFAULTS[cls]


@dataclass(frozen=True)
class Params:
    scenario: ScenarioParams = ScenarioParams()
    reference: ReferenceParams = ReferenceParams()
    airframe: AirframeParams = AirframeParams()
    rotor: RotorParams = RotorParams()
    actuator: ActuatorParams = ActuatorParams()
    disturbance: DisturbanceParams = DisturbanceParams()
    sensors: SensorParams = SensorParams()
    initial: InitialParams = InitialParams()
    ekf: EkfParams = EkfParams()
    outer_loop: OuterLoopParams = OuterLoopParams()
    lost_control: LostControlParams = LostControlParams()
    # Each controller's and estimator's section where it differs from its defaults, (name, section)
    # sorted: read them as params.NAME (params.iasmc), change them with params.replace(NAME=...).
    controllers: tuple[tuple[str, Any], ...] = ()
    truth: TruthParams = TruthParams()
    uncertainty: UncertaintyParams = UncertaintyParams()
    # What loading had to say (deprecated keys, torque limits beyond the rotors' authority): printed
    # once by the command line, one line each. Not a parameter: never compared, never saved.
    notes: tuple[str, ...] = field(default=(), compare=False)

    def __getattr__(self, name: str) -> Any:
        # only for names that are not fields: a controller's section
        if name.startswith("__"):
            raise AttributeError(name)
        for n, section in object.__getattribute__(self, "__dict__").get("controllers", ()):
            if n == name:
                return section
        cls = _plugin_sections().get(name)
        if cls is None:
            raise AttributeError(f"no parameter section {name!r}")
        return _default(cls)

    def replace(self, **sections: Any) -> Params:
        own = {k: v for k, v in sections.items() if k in _FIELDS}
        ctl = dict(self.controllers)
        specs = _plugin_sections()
        for name, section in sections.items():
            if name in _FIELDS:
                continue
            if name not in specs:
                raise TypeError(f"no parameter section {name!r}")
            ctl[name] = section
        kept = tuple(sorted((n, v) for n, v in ctl.items() if v != _default(specs[n])))
        return dataclasses.replace(self, **own, controllers=kept)

    def value(self, dotted: str) -> Any:
        """The value of `section.key`; `truth.section.key` is the truth where set, else the believed value."""
        section, key = dotted.split(".", 1)
        if section == "truth":
            v = self.truth.get(key)
            return self.value(key) if v is None else v
        if section == "uncertainty":
            return self.uncertainty.enabled if key == "enabled" else dict(self.uncertainty.draws).get(key)
        return getattr(getattr(self, section), key)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Every section as plain values; [truth] and [uncertainty] only where set, as a --config file
        writes them (dotted keys; distributions as their text)."""
        out = {name: dataclasses.asdict(getattr(self, name)) for name in SECTIONS}
        if self.truth.values:
            out["truth"] = {k: list(v) if isinstance(v, tuple) else v for k, v in self.truth.values}
        if self.uncertainty.draws or not self.uncertainty.enabled:
            draws = {k: [str(d) for d in v] if isinstance(v, tuple) else str(v) for k, v in self.uncertainty.draws}
            out["uncertainty"] = {"enabled": self.uncertainty.enabled, **draws}
        return out


def _is_vec3(tp: Any) -> bool:
    return get_origin(tp) is tuple and len(get_args(tp)) == 3


def _coerce(value: Any, tp: Any, key: str, source: str) -> Any:
    """Convert a TOML value to the field's type, or raise a ParamError naming key and source."""
    where = f"{key} in {source}"
    if _is_vec3(tp):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value] * 3  # a scalar sets all three axes
        if isinstance(value, tuple):
            value = list(value)
        if not isinstance(value, list) or len(value) != 3:
            raise ParamError(f"{where}: expected a number or a list of 3 numbers (got {value_text(value)})")
        return tuple(_coerce(v, float, key, source) for v in value)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamError(f"{where}: expected a number (got {value_text(value)})")
        value = float(value)
        if not math.isfinite(value):
            raise ParamError(f"{where}: must be finite (got {value_text(value)})")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParamError(f"{where}: expected an integer (got {value_text(value)})")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ParamError(f"{where}: expected true or false (got {value_text(value)})")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ParamError(f"{where}: expected a string (got {value_text(value)})")
        return value
    raise ParamError(f"{where}: unsupported type {tp}")  # pragma: no cover - schema bug


def _check(value: Any, f: dataclasses.Field, key: str, source: str) -> None:
    check, choices = f.metadata.get("check", ""), f.metadata.get("choices", ())
    values = value if isinstance(value, tuple) else (value,)
    where = f"{key} in {source}"
    if choices and value not in choices:
        raise ParamError(f"{where}: must be one of {', '.join(choices)} (got {value_text(value)})")
    for v in values:
        if check == "positive" and not v > 0:
            raise ParamError(f"{where}: must be > 0 (got {value_text(value)})")
        if check in ("nonneg", "nonneg_int") and not v >= 0:
            raise ParamError(f"{where}: must be >= 0 (got {value_text(value)})")


def _apply_section(base: Any, section: str, values: dict[str, Any], source: str) -> Any:
    cls = type(base)
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    changes = {}
    for key, raw in values.items():
        full = f"{section}.{key}"
        if key not in fields:
            known = ", ".join(sorted(fields))
            close = difflib.get_close_matches(key, list(fields), n=1)
            hint = f"did you mean {section}.{close[0]}? " if close else ""
            raise ParamError(f"unknown key {full} in {source} ({hint}known keys of [{section}]: {known})")
        value = _coerce(raw, hints[key], full, source)
        _check(value, fields[key], full, source)
        changes[key] = value
    return dataclasses.replace(base, **changes)


def _check_section(section: str, obj: Any, source: str) -> None:
    """Rules between the keys of one section (a controller's spec declares its own)."""
    spec = _controller_specs().get(section) if section not in BASE_SECTIONS else None
    if spec is not None and spec.check is not None:
        spec.check(obj, source)


def update_section(obj: Any, section: str, changes: dict[str, Any], source: str) -> Any:
    """A section with some keys changed, checked like a loaded one (a ParamError names the key): how the
    controllers' gain methods validate what the parameter protocol, sweeps and tuners give them."""
    new = _apply_section(obj, section, changes, source) if changes else obj
    _check_section(section, new, source)
    return new


# Keys that moved: old section.key -> new one; the old keeps working for one release, with a note.
MOVED_KEYS = {("iasmc", "rate_sp_dot"): ("outer_loop", "rate_sp_dot")}
# The classical SMC read [iasmc] before it had [smc]: these [iasmc] keys still set the SMC's, for one
# release, unless the same layer sets the [smc] key itself.
SMC_FROM_IASMC = {"lambda_per_s": "lambda_per_s", "k_max": "k", "surface": "surface", "k_unit": "k_unit"}


def _migrate(layer: dict[str, Any], source: str, notes: list[str]) -> dict[str, Any]:
    """The layer with deprecated keys mapped to their new homes, and a note for each."""
    layer = {sec: dict(v) if isinstance(v, dict) else v for sec, v in layer.items()}
    for (old_sec, old_key), (new_sec, new_key) in MOVED_KEYS.items():
        values = layer.get(old_sec)
        if isinstance(values, dict) and old_key in values:
            layer.setdefault(new_sec, {})
            if isinstance(layer[new_sec], dict):
                layer[new_sec].setdefault(new_key, values[old_key])
            del values[old_key]
            notes.append(f"{old_sec}.{old_key} (in {source}) is deprecated: use {new_sec}.{new_key}, which it set")
    ias, smc = layer.get("iasmc"), layer.get("smc")
    if isinstance(ias, dict) and (smc is None or isinstance(smc, dict)):
        moved = {
            SMC_FROM_IASMC[k]: v for k, v in ias.items() if k in SMC_FROM_IASMC and SMC_FROM_IASMC[k] not in (smc or {})
        }
        if moved:
            layer["smc"] = {**(smc or {}), **moved}
            keys = ", ".join(f"iasmc.{k}" for k in ias if k in SMC_FROM_IASMC and SMC_FROM_IASMC[k] in moved)
            notes.append(
                f"{keys} (in {source}) also set the classical SMC's smc.{', smc.'.join(moved)}, as before [smc] existed; "
                "deprecated: set [smc] keys for the SMC (next release, [iasmc] sets the IASMC only)"
            )
    return layer


def apply_layer(params: Params, layer: dict[str, Any], source: str, notes: list[str] | None = None) -> Params:
    """Overlay one parsed TOML document (sections of keys) onto params."""
    layer = _migrate(layer, source, notes if notes is not None else [])
    updates = {}
    for section, values in layer.items():
        if section in ("truth", "uncertainty"):
            if not isinstance(values, dict):
                raise ParamError(f"{section} in {source}: expected a [{section}] table of keys")
            apply = _apply_truth if section == "truth" else _apply_uncertainty
            updates[section] = apply(getattr(params, section), values, source)
            continue
        if section not in SECTIONS:
            close = difflib.get_close_matches(section, [*SECTIONS, "truth", "uncertainty"], n=1)
            hint = f"did you mean [{close[0]}]? " if close else ""
            known = ", ".join([*SECTIONS, "truth", "uncertainty"])
            raise ParamError(f"unknown section [{section}] in {source} ({hint}known: {known})")
        if not isinstance(values, dict):
            raise ParamError(f"{section} in {source}: expected a [{section}] table of keys")
        updates[section] = _apply_section(getattr(params, section), section, values, source)
    return params.replace(**updates)


_FIELDS = frozenset(f.name for f in dataclasses.fields(Params))


def _read_toml(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParamError(f"{source}: not valid TOML ({exc})") from None


def scenario_names() -> list[str]:
    folder = resources.files("sitl_iasmc") / "scenarios"
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


def scenario_source(name: str) -> tuple[str, str]:
    """(TOML text, display path) of a shipped scenario."""
    path = resources.files("sitl_iasmc") / "scenarios" / f"{name}.toml"
    if not path.is_file():
        raise ParamError(f"unknown scenario {name!r} (known: {', '.join(scenario_names())})")
    return path.read_text(), f"scenarios/{name}.toml"


def uncertainty_items(source: str) -> list[str]:
    """The [uncertainty] section of a shipped scenario or a TOML file, as `--set` items (what `tune
    --uncertainty` layers under the run's own --set); a ParamError if it has none."""
    if "/" not in source and not source.endswith(".toml") and source in scenario_names():
        text, where = scenario_source(source)
    else:
        try:
            text, where = Path(source).read_text(), source
        except UnicodeDecodeError as exc:
            raise ParamError(
                f"--uncertainty {source}: not UTF-8 text (byte {exc.start}): a TOML file is UTF-8"
            ) from None
        except OSError as exc:
            known = ", ".join(scenario_names())
            raise ParamError(
                f"--uncertainty {source}: neither a scenario ({known}) nor a readable file ({exc.strerror})"
            ) from None
    table = _read_toml(text, where).get("uncertainty")
    if not isinstance(table, dict) or not flatten_keys(table):
        raise ParamError(f"--uncertainty {source}: {where} has no [uncertainty] section")
    return [
        SetItem(f"uncertainty.{k}={json.dumps(v)}", f"--uncertainty {source} ({where} [uncertainty] {k})")
        for k, v in flatten_keys(table).items()
    ]


class SetItem(str):
    """A `section.key=value` override that did not come from `--set`: a `--grid` value, a `--spec` file's
    [set] entry, a key of `--uncertainty FILE`. It is the item's text (it goes wherever a --set item
    goes); load_params names its `source` in errors and notes, not `--set ITEM`."""

    source: str

    def __new__(cls, item: str, source: str = "") -> SetItem:
        self = super().__new__(cls, item)
        self.source = source or f"--set {item}"
        return self

    def __reduce__(self):  # (pickled to sweep workers with its source)
        return SetItem, (str(self), self.source)


def set_source(item: str) -> str:
    """Where an override came from, as messages name it: `--set ITEM`, or a SetItem's own source."""
    return getattr(item, "source", "") or f"--set {item}"


def parse_set(item: str) -> tuple[str, str, Any]:
    """`section.key=value` -> (section, key, value); value parsed as TOML (a 3-vector as `[a,b,c]` or
    `a,b,c`; a scalar sets all three axes), else taken as a string (bare words such as `none`)."""
    if "=" not in item or "." not in item.split("=", 1)[0]:
        where = set_source(item) if isinstance(item, SetItem) else f"--set {item!r}"
        raise ParamError(f"{where}: expected section.key=value (e.g. actuator.delay_s=0.01)")
    path, text = item.split("=", 1)
    section, key = path.strip().split(".", 1)
    text = text.strip()
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text  # bare words such as `none` or `gauss-markov`
        if "," in text and not text.startswith("["):  # `1,2,3` for `[1,2,3]`
            try:
                value = tomllib.loads(f"v = [{text}]")["v"]
            except tomllib.TOMLDecodeError:
                pass
    return section, key, value


def _check_consistency(p: Params, source: str) -> None:
    """Cross-field rules that no single key can check."""
    s = p.scenario
    ratio = s.control_dt_s / s.physics_dt_s
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ParamError(
            f"scenario.control_dt_s ({s.control_dt_s}) must be a whole multiple of "
            f"scenario.physics_dt_s ({s.physics_dt_s}) in {source}"
        )
    from sitl_iasmc.estimation import registry as estimators

    try:
        estimators.get(s.estimator)
    except ParamError as exc:
        raise ParamError(f"scenario.estimator in {source}: {exc}") from None
    if p.rotor.speed_min_rad_s >= p.rotor.speed_max_rad_s:
        raise ParamError(
            f"rotor.speed_min_rad_s ({p.rotor.speed_min_rad_s}) must be below "
            f"rotor.speed_max_rad_s ({p.rotor.speed_max_rad_s}) in {source}"
        )
    for section in SECTIONS:
        _check_section(section, getattr(p, section), source)


def load_params(
    scenario: str | None = "paper-attitude",
    config: str | Path | None = None,
    overrides: list[str] | tuple[str, ...] = (),
    seed: int | None = None,
) -> Params:
    """Build the Params of a run from a scenario name, an optional config file and --set overrides."""
    params = Params()
    sources: list[str] = []
    notes: list[str] = []
    if scenario:
        text, src = scenario_source(scenario)
        params = apply_layer(params, _read_toml(text, src), src, notes)
        sources.append(src)
    if config is not None:
        path = Path(config)
        try:
            text = path.read_text()
        except OSError as exc:
            raise ParamError(f"--config {path}: cannot read ({exc.strerror})") from None
        except UnicodeDecodeError as exc:
            raise ParamError(f"--config {path}: not UTF-8 text (byte {exc.start}): a TOML file is UTF-8") from None
        params = apply_layer(params, _read_toml(text, str(path)), str(path), notes)
        sources.append(str(path))
    for item in overrides:
        section, key, value = parse_set(item)
        source = set_source(item)
        params = apply_layer(params, {section: {key: value}}, source, notes)
        sources.append(source.split(" ", 1)[0])  # --set, --grid, --spec, --uncertainty
    if seed is not None:
        if seed < 0:
            raise ParamError(f"--seed must be >= 0 (got {seed})")
        params = params.replace(scenario=dataclasses.replace(params.scenario, seed=seed))
    _check_consistency(params, " + ".join(sources) or "defaults")
    from sitl_iasmc.allocation import authority_warnings  # (allocation reads these dataclasses)

    notes += authority_warnings(params.airframe, params.rotor, params.actuator.torque_limit_nm)
    return dataclasses.replace(params, notes=tuple(notes))
